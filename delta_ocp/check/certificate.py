"""The one certificate: is a motion feasible for a problem, judged exactly, in one place.

Every solver's answer (a :class:`~delta_ocp.trajectory.piecewise.PiecewisePolynomial`)
goes through :func:`certify`, and the verdict in every table, CSV row, plot and CLI
answer is this record's. Nothing is sampled:

- rate limits: the exact peaks of |q'|, |q''|, |q'''| on every piece (end points and
  real roots of the next derivative), as ratios peak / limit;
- joint range: the exact joint-angle extremes over the whole motion (end points and
  real roots of q' on every piece), as excess / range width;
- the task: the joint angles at the key-point breakpoints against the knots, and
  the velocity at both ends against rest, each relative (range width, velocity limit);
- for segment-time answers, the segment times against the problem's time bounds.

Each check gives a relative violation (<= 0 means met). ``max_violation`` is the
largest over the problem's limits (rates and joint range), ``task_violation`` the
largest over the task's conditions (key points, rest, time bounds), and the motion
is feasible when both are at most :data:`FEASIBILITY_TOLERANCE`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .limits import check_limits
from .peaks import exact_peaks

__all__ = ["FEASIBILITY_TOLERANCE", "Certificate", "certify"]

#: The one feasibility threshold: a relative excess (over a rate limit, of the joint range
#: width, ...) of at most this much counts as feasible, for every solver and every table.
FEASIBILITY_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Certificate:
    """The exact verdict on one motion (radians, seconds; ratios are dimensionless).

    Attributes
    ----------
    duration_s : float
    peak_velocity_rad_s, peak_acceleration_rad_s2, peak_jerk_rad_s3 : float
        Largest |q'|, |q''|, |q'''| over the motion and the joints (limited or not).
    velocity_ratio, acceleration_ratio, jerk_ratio : float
        Largest peak / limit over pieces and joints (NaN where the order is not limited).
    min_angle_rad, max_angle_rad : ndarray (J,)
        Exact joint-angle extremes over the whole motion.
    joint_range_violation : float
        max(lower - min angle, max angle - upper) / (upper - lower) over the joints.
    key_point_violation : float
        Largest |q(key-point time) - knot| / range width; inf when the motion does not
        say where its key points are and the task has interior ones.
    rest_violation : float
        Largest |q'| at the start and the end / velocity limit.
    time_bounds_violation : float
        For segment-time answers: largest excess of a segment time outside the bounds,
        relative to the upper bound (NaN when the answer has no segment times).
    max_violation : float
        The largest violation of the problem's limits: rate ratios minus 1 for the
        limited orders, and the joint range violation (<= 0: every limit met).
    task_violation : float
        The largest of the key-point, rest and time-bounds violations (>= 0: these are
        met exactly only up to rounding).
    feasible : bool
        ``max(max_violation, task_violation) <= FEASIBILITY_TOLERANCE``.
    """

    duration_s: float
    peak_velocity_rad_s: float
    peak_acceleration_rad_s2: float
    peak_jerk_rad_s3: float
    velocity_ratio: float
    acceleration_ratio: float
    jerk_ratio: float
    min_angle_rad: np.ndarray
    max_angle_rad: np.ndarray
    joint_range_violation: float
    key_point_violation: float
    rest_violation: float
    time_bounds_violation: float
    max_violation: float
    task_violation: float
    feasible: bool


def _key_point_violation(trajectory, knots) -> float:
    """Largest |q - knot| at the key points, rad; inf if the motion cannot show it passes them.

    A motion that does not say where its key points are (``key_point_breaks`` None)
    is checked at its ends only when the task has no interior key point; otherwise it
    is not a solution of the task (e.g. a pick-to-place reference that ignores the path).
    """
    positions = trajectory.key_point_positions()
    if positions is None or positions.shape != knots.shape:
        if knots.shape[0] > 2:
            return float("inf")
        positions = trajectory.position(trajectory.breakpoints_s[[0, -1]])
    return float(np.max(np.abs(positions - knots)))


def certify(problem, trajectory, segment_times_s=None) -> Certificate:
    """Return the exact :class:`Certificate` of ``trajectory`` for ``problem``.

    Parameters
    ----------
    problem : SegmentTimeProblem
        Supplies the limits, the joint range (its geometry), the knots and the bounds.
    trajectory : PiecewisePolynomial
    segment_times_s : array_like (n,), optional
        The segment times of a segment-time answer, checked against the time bounds.
    """
    peaks = exact_peaks(trajectory.coefficients[None], trajectory.durations_s[None]).squeeze()
    lower, upper = problem.geometry.joint_limits_rad
    width = upper - lower
    low, high = trajectory.angle_range()
    range_violation = float(np.max(np.maximum(lower - low, high - upper)) / width)
    # The batched checker's ratios and limit violation, for a batch of one motion.
    check = check_limits(peaks, problem.limits, joint_range_violation=np.array([range_violation]))
    knots = problem.knots_rad
    key_violation = _key_point_violation(trajectory, knots) / width
    end_rates = np.abs(trajectory.velocity(trajectory.breakpoints_s[[0, -1]]))
    rest_violation = float(np.max(end_rates / problem.limits.max_velocity_rad_s))
    bounds_violation = float("nan")
    if segment_times_s is not None:
        times = np.asarray(segment_times_s, dtype=float)
        t_low, t_high = problem.time_bounds_s
        bounds_violation = float(np.max(np.maximum(t_low - times, times - t_high)) / t_high)
    max_violation = float(check.max_violation[0])
    task_violation = max(key_violation, rest_violation)
    if np.isfinite(bounds_violation):
        task_violation = max(task_violation, bounds_violation)
    return Certificate(
        duration_s=trajectory.duration_s,
        peak_velocity_rad_s=float(np.max(peaks.velocity_rad_s)),
        peak_acceleration_rad_s2=float(np.max(peaks.acceleration_rad_s2)),
        peak_jerk_rad_s3=float(np.max(peaks.jerk_rad_s3)),
        velocity_ratio=float(check.velocity_ratio[0]),
        acceleration_ratio=float(check.acceleration_ratio[0]),
        jerk_ratio=float(check.jerk_ratio[0]),
        min_angle_rad=low,
        max_angle_rad=high,
        joint_range_violation=range_violation,
        key_point_violation=key_violation,
        rest_violation=rest_violation,
        time_bounds_violation=bounds_violation,
        max_violation=max_violation,
        task_violation=float(task_violation),
        feasible=bool(max(max_violation, task_violation) <= FEASIBILITY_TOLERANCE),
    )
