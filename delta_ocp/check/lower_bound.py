"""A proven lower bound on the motion time through the key points: per joint, then the max.

Any motion of the robot through the key points moves each joint through its knot
values ``p_0, ..., p_n`` in order, from rest to rest, under that joint's limits, so the
minimum time of that one-joint problem (relaxed further below) bounds every motion's
time from below, and so does the maximum over the joints. Nothing here depends on a
trajectory family: it bounds the optimal-control answer and every spline alike.

The argument, for one joint with limits V (velocity), A (acceleration, optional) and
J (jerk, optional):

1. **Runs.** Merge consecutive knot steps of the same direction (zero steps are
   dropped): the joint's key sequence becomes runs of distances D_1, ..., D_m with
   alternating directions. At a reversal key point p_k (a local maximum, say) the
   motion attains on [t_{k-1}, t_{k+1}] a maximum M >= p_k > max(p_{k-1}, p_{k+1}),
   so inside that interval, where q' = 0. Choosing each turning instant as the extreme
   over [previous turning instant, t_{k+1}] keeps them ordered, and between two
   consecutive turning instants the joint travels at least the run's distance
   (overshoot only adds). So the motion splits into m sub-motions, each starting and
   ending with q' = 0, the first from the start and the last to the end, with
   travel >= D_i; the time is at least the sum of the sub-motions' minimum times.
2. **Without a jerk limit** the minimum time to travel at least D from q' = 0 to
   q' = 0 is the bang-(coast)-bang time, whatever the accelerations at the ends:
   q'(t) <= min(V, A t, A (T - t)) pointwise, whose integral must reach D. That gives
   ``D / V + V / A`` if D >= V^2 / A, else ``2 sqrt(D / A)`` (``D / V`` with no
   acceleration limit).
3. **With a jerk limit**, a joint without reversals (m = 1) runs rest to rest with
   q'' = 0 at both ends, whose exact minimum is the double-S time
   (:func:`double_s_time`). At a reversal only q' = 0 is forced (q'' need not vanish
   there), so for m > 1 each sub-motion uses the envelope bound: q'(t) <= min(V,
   G_start(t), G_end(T - t)) with G(t) = integral_0^t min(J s, A) ds at an end of the
   whole motion (q'' = 0 there) and G(t) = A t at a turning instant (any q''); the
   smallest T whose envelope integral reaches D_i is valid (and at least the
   bang-(coast)-bang time).

The bound is the per-joint total, maximised over joints (radians, seconds).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import DeltaOCPError

__all__ = [
    "JointLowerBound",
    "bang_coast_bang_time",
    "double_s_time",
    "envelope_time",
    "joint_runs",
    "per_joint_lower_bound",
]

#: Steps smaller than this (rad) are treated as no motion when splitting into runs.
_STEP_TOLERANCE_RAD = 1e-12


@dataclass(frozen=True)
class JointLowerBound:
    """The per-joint lower bound and its parts.

    Attributes
    ----------
    bound_s : float, max over joints of ``per_joint_s``
    per_joint_s : ndarray (J,), each joint's proven minimum time
    runs_rad : tuple of ndarray, per joint the run distances (alternating directions)
    binding_joint : int, the joint attaining the bound
    """

    bound_s: float
    per_joint_s: np.ndarray
    runs_rad: tuple[np.ndarray, ...]
    binding_joint: int


def _positive(name: str, value) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise DeltaOCPError(f"{name} must be finite and > 0, got {value!r}")
    return number


def joint_runs(values_rad) -> np.ndarray:
    """Return the distances of the monotone runs of one joint's key values, in order (rad)."""
    steps = np.diff(np.asarray(values_rad, dtype=float))
    steps = steps[np.abs(steps) > _STEP_TOLERANCE_RAD]
    runs: list[float] = []
    for step in steps:
        if runs and math.copysign(1.0, step) == math.copysign(1.0, runs[-1]):
            runs[-1] += step
        else:
            runs.append(float(step))
    return np.abs(np.array(runs, dtype=float))


def bang_coast_bang_time(distance_rad, max_velocity_rad_s, max_acceleration_rad_s2=None) -> float:
    """Minimum time to travel ``distance_rad`` from q' = 0 to q' = 0 (no jerk limit), s."""
    distance = float(distance_rad)
    if distance < 0.0:
        raise DeltaOCPError(f"distance_rad must be >= 0, got {distance_rad!r}")
    v = _positive("max_velocity_rad_s", max_velocity_rad_s)
    if max_acceleration_rad_s2 is None:
        return distance / v
    a = _positive("max_acceleration_rad_s2", max_acceleration_rad_s2)
    if distance >= v * v / a:  # reaches V: accelerate V/A, coast, decelerate V/A
        return distance / v + v / a
    return 2.0 * math.sqrt(distance / a)


def _ramp_time(peak_velocity: float, a: float, j: float) -> float:
    """Time to go from rest (q'' = 0) to ``peak_velocity`` with q'' = 0 again, jerk-limited."""
    if peak_velocity * j >= a * a:  # A is reached: ramp A/J, hold, ramp A/J
        return a / j + peak_velocity / a
    return 2.0 * math.sqrt(peak_velocity / j)


def double_s_time(distance_rad, max_velocity_rad_s, max_acceleration_rad_s2, max_jerk_rad_s3):
    """Minimum rest-to-rest time (q' = q'' = 0 at both ends) over ``distance_rad``, s.

    The classic jerk-limited double-S profile: symmetric acceleration and deceleration
    from rest to a peak velocity v_p <= V, with a cruise at V when the distance allows;
    ``max_acceleration_rad_s2`` may be None (then only V and J limit it).
    """
    distance = float(distance_rad)
    if distance < 0.0:
        raise DeltaOCPError(f"distance_rad must be >= 0, got {distance_rad!r}")
    v = _positive("max_velocity_rad_s", max_velocity_rad_s)
    j = _positive("max_jerk_rad_s3", max_jerk_rad_s3)
    a = (
        math.inf
        if max_acceleration_rad_s2 is None
        else _positive("max_acceleration_rad_s2", max_acceleration_rad_s2)
    )
    if distance == 0.0:
        return 0.0
    ramp_to_v = _ramp_time(v, a, j)
    if distance >= v * ramp_to_v:  # the ramps up and down to V cover v * ramp_to_v
        return distance / v + ramp_to_v
    # V is not reached; the peak v_p satisfies distance = v_p * ramp(v_p).
    if math.isfinite(a):
        peak = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * distance / a))
        if peak * j >= a * a:
            return 2.0 * _ramp_time(peak, a, j)
    return 4.0 * (distance / (2.0 * j)) ** (1.0 / 3.0)  # pure jerk ramps, A not reached


def _reach(t: float, a: float, j: float | None, at_rest: bool) -> float:
    """Largest q' reachable in time t from q' = 0 (q'' = 0 too when ``at_rest``)."""
    if j is None or not at_rest or not math.isfinite(j):
        return a * t
    if not math.isfinite(a) or t <= a / j:
        return 0.5 * j * t * t
    return a * t - 0.5 * a * a / j


def _envelope_distance(total_s: float, v, a, j, start_at_rest, end_at_rest) -> float:
    """Integral over [0, T] of min(V, reach_start(t), reach_end(T - t))."""

    def envelope(t):
        return min(v, _reach(t, a, j, start_at_rest), _reach(total_s - t, a, j, end_at_rest))

    # Breakpoints of the pieces (each piece is a polynomial of degree <= 2, so Simpson
    # is exact on it): the kinks of both reach curves, where each meets V, their crossing.
    points = {0.0, total_s}
    for at_rest, mirror in ((start_at_rest, False), (end_at_rest, True)):
        kinks = []
        if j is not None and at_rest and math.isfinite(a):
            kinks.append(a / j)
        for time_to_v in _times_to_velocity(v, a, j, at_rest):
            kinks.append(time_to_v)
        for kink in kinks:
            if 0.0 < kink < total_s:
                points.add(total_s - kink if mirror else kink)
    points.add(_crossing(total_s, a, j, start_at_rest, end_at_rest))
    grid = sorted(points)
    area = 0.0
    for left, right in itertools.pairwise(grid):
        middle = 0.5 * (left + right)
        area += (right - left) * (envelope(left) + 4.0 * envelope(middle) + envelope(right)) / 6
    return area


def _times_to_velocity(v, a, j, at_rest) -> list[float]:
    if j is None or not at_rest or not math.isfinite(j):
        return [v / a] if math.isfinite(a) else [0.0]
    if math.isfinite(a) and v * j >= a * a / 2.0:
        return [v / a + 0.5 * a / j]
    return [math.sqrt(2.0 * v / j)]


def _crossing(total_s, a, j, start_at_rest, end_at_rest) -> float:
    """The t where reach_start(t) = reach_end(T - t) (one crosses upward, one downward)."""
    low, high = 0.0, total_s
    for _ in range(80):
        middle = 0.5 * (low + high)
        if _reach(middle, a, j, start_at_rest) < _reach(total_s - middle, a, j, end_at_rest):
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def envelope_time(
    distance_rad,
    max_velocity_rad_s,
    max_acceleration_rad_s2,
    max_jerk_rad_s3=None,
    *,
    start_at_rest: bool,
    end_at_rest: bool,
) -> float:
    """Smallest T whose velocity envelope covers ``distance_rad`` (a proven lower bound), s.

    q'(t) <= min(V, reach_start(t), reach_end(T - t)), where an end ``at_rest`` has
    q'' = 0 (jerk-limited reach J t^2 / 2, then A t - A^2 / 2J) and any other end only
    q' = 0 (reach A t). The integral of the envelope increases with T; bisection finds
    the T where it equals the distance.
    """
    distance = float(distance_rad)
    v = _positive("max_velocity_rad_s", max_velocity_rad_s)
    a = _positive("max_acceleration_rad_s2", max_acceleration_rad_s2)
    j = None if max_jerk_rad_s3 is None else _positive("max_jerk_rad_s3", max_jerk_rad_s3)
    if distance <= 0.0:
        return 0.0
    low, high = 0.0, bang_coast_bang_time(distance, v, a) + 4.0 * (a / j if j else 0.0) + 1.0
    for _ in range(80):
        middle = 0.5 * (low + high)
        covered = _envelope_distance(middle, v, a, j, start_at_rest, end_at_rest)
        if covered < distance:
            low = middle
        else:
            high = middle
    return low  # the largest T known to fall short: still a lower bound


def _joint_time(runs, v, a, j) -> float:
    if runs.size == 0:
        return 0.0
    if j is not None and runs.size == 1:  # no reversal: rest to rest, q'' = 0 at both ends
        return double_s_time(runs[0], v, a, j)
    if j is None or a is None:  # q'' is free at a turning point: no jerk argument there
        return float(sum(bang_coast_bang_time(d, v, a) for d in runs))
    last = runs.size - 1
    return float(
        sum(
            envelope_time(d, v, a, j, start_at_rest=i == 0, end_at_rest=i == last)
            for i, d in enumerate(runs)
        )
    )


def per_joint_lower_bound(knots_rad, limits) -> JointLowerBound:
    """Return the proven lower bound of the motion time through ``knots_rad`` (K, J).

    ``limits`` is a :class:`~delta_ocp.check.limits.KinematicLimits`; see the module
    docstring for the argument.
    """
    knots = np.asarray(knots_rad, dtype=float)
    if knots.ndim != 2 or knots.shape[0] < 2:
        raise DeltaOCPError(f"knots_rad must have shape (K >= 2, J), got {knots.shape}")
    per_joint, all_runs = [], []
    for joint in range(knots.shape[1]):
        runs = joint_runs(knots[:, joint])
        limit = [None if lim is None else float(lim[joint]) for lim in _limits(limits)]
        per_joint.append(_joint_time(runs, *limit))
        all_runs.append(runs)
    times = np.array(per_joint)
    binding = int(np.argmax(times))
    return JointLowerBound(float(times[binding]), times, tuple(all_runs), binding)


def _limits(limits):
    return (limits.max_velocity_rad_s, limits.max_acceleration_rad_s2, limits.max_jerk_rad_s3)
