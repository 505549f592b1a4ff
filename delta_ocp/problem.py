"""The segment-time problem: one frozen record every solver takes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .check.certificate import Certificate, certify
from .check.joint_range import joint_range_violation
from .check.limits import KinematicLimits, LimitCheck, check_limits
from .check.peaks import ORDERS, SplinePeaks, exact_peaks
from .errors import DeltaOCPError
from .robot.geometry import PAPER_GEOMETRY, DeltaGeometry
from .robot.kinematics import inverse_kinematics
from .tasks.clearance import ClearancePlane
from .tasks.gate_path import PAPER_KEY_POINTS_MM
from .trajectory.family import SplineFamily, spline_family
from .trajectory.spline import JointSpline, fit_spline, validate_segment_times
from .trajectory.spline_system import DEFAULT_DEGREES, prepare_knots

__all__ = [
    "MAX_SEGMENT_TIME_S",
    "MIN_SEGMENT_TIME_S",
    "SegmentTimeProblem",
    "SwarmEvaluation",
    "paper_problem",
    "validate_time_bounds",
]

#: Validated range of a segment time and of the time bounds, s (1 ms to 1000 s). Inside it
#: the spline system stays solvable and every peak (jerk ~ angle / t^3 <= ~1e11 rad/s^3)
#: and total time stays finite; 1e-300 s makes the system singular, 1e308 s sums to inf.
MIN_SEGMENT_TIME_S = 1e-3
MAX_SEGMENT_TIME_S = 1e3


@dataclass(frozen=True)
class SwarmEvaluation:
    """Objective and exact feasibility of B time vectors at once.

    Attributes
    ----------
    total_time_s : ndarray (B,)
    check : LimitCheck (ratios, max_violation and feasible flag, each (B,))
    peaks : SplinePeaks, arrays (B, n, J)
    """

    total_time_s: np.ndarray
    check: LimitCheck
    peaks: SplinePeaks


@dataclass(frozen=True)
class SegmentTimeProblem:
    """Minimise t_1 + ... + t_n subject to exact joint limits over the whole motion.

    Parameters
    ----------
    key_points_mm : array_like (n + 1, 3)
        Cartesian key points in path order; turned into joint knots by IK.
    limits : KinematicLimits
    time_bounds_s : (lower, upper)
        Bounds on every segment time, s (0 < lower < upper).
    degrees : tuple of int
        Polynomial degree per segment.
    geometry : DeltaGeometry
    clearance : ClearancePlane, optional
        An obstacle plane the effector must stay beyond over part of the path. It is
        not part of the exact certificate (forward kinematics is not polynomial):
        solvers that support it impose it at their transcription points and every
        result's margin is measured densely (``delta_ocp.analysis.cartesian``).
    """

    key_points_mm: np.ndarray
    limits: KinematicLimits
    time_bounds_s: tuple[float, float] = (0.05, 0.1)
    degrees: tuple[int, ...] = DEFAULT_DEGREES
    geometry: DeltaGeometry = PAPER_GEOMETRY
    clearance: ClearancePlane | None = None
    knots_rad: np.ndarray = field(init=False, repr=False)
    _prepared_knots: object = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        structure = spline_family(self.degrees)
        object.__setattr__(self, "degrees", structure.degrees)
        points = np.array(self.key_points_mm, dtype=float)
        if points.shape != (structure.n_segments + 1, 3):
            raise DeltaOCPError(
                f"key_points_mm must have shape ({structure.n_segments + 1}, 3) for degrees "
                f"{'-'.join(map(str, structure.degrees))}, got {points.shape}"
            )
        knots = inverse_kinematics(points, self.geometry)  # raises on unreachable / limits
        lower, upper = validate_time_bounds(self.time_bounds_s)
        if self.clearance is not None:
            if not isinstance(self.clearance, ClearancePlane):
                raise DeltaOCPError(f"clearance must be a ClearancePlane, got {self.clearance!r}")
            self.clearance.segments(structure.n_segments)  # raises naming bad key points
        if not isinstance(self.limits, KinematicLimits):
            raise DeltaOCPError(f"limits must be a KinematicLimits, got {type(self.limits)}")
        for array in (points, knots):
            array.setflags(write=False)
        object.__setattr__(self, "key_points_mm", points)
        object.__setattr__(self, "time_bounds_s", (lower, upper))
        object.__setattr__(self, "knots_rad", knots)
        prepared = prepare_knots(knots, structure.degrees) if structure.n_free == 0 else knots
        object.__setattr__(self, "_prepared_knots", prepared)

    @property
    def family(self) -> SplineFamily:
        """The trajectory family of ``degrees`` (free coefficients: :meth:`free_coefficients`)."""
        return spline_family(self.degrees)

    @property
    def free_rule_order(self) -> int:
        """r of the swarm rule for free coefficients: 2 with an acceleration limit, else 1."""
        return 2 if self.limits.max_acceleration_rad_s2 is not None else 1

    def free_coefficients(self, segment_times_s) -> np.ndarray | None:
        """The free coordinates z (B, n_free, J) a time vector alone implies (None: none).

        The rule (for swarms and every time-only evaluation of a family with free
        coefficients): z minimises the integrated squared r-th derivative of the motion
        for the given times, a linear least squares under the spline's equality
        conditions solved in closed form per time vector (batched), with r = 2 (the
        acceleration) when an acceleration limit is given and r = 1 (the velocity)
        otherwise. Measured with the improved PSO on the paper task (median of 5 seeds,
        benchmarks/bench_free_families.py, 4-4-4-4, 4-5-5-4, 5-5-5-5 under v, v + a,
        v + a + j) it beats the minimum-norm member (z = 0) in all 9 cases, and the
        minimum squared jerk in 8 (5-5-5-5 with a jerk limit: 0.2813 against 0.2806 s).
        """
        if self.family.n_free == 0:
            return None
        return self.family.minimum_jerk_free(segment_times_s, self.knots_rad, self.free_rule_order)

    def validate_times(self, segment_times_s) -> np.ndarray:
        """Return user-given times as a float array (n,); raise naming a bad one.

        Each must lie in [MIN_SEGMENT_TIME_S, MAX_SEGMENT_TIME_S] (not only in the
        problem's bounds: checking a motion outside them is allowed).
        """
        times = np.asarray(segment_times_s, dtype=float)
        if times.shape != (self.n_segments,):
            raise DeltaOCPError(
                f"segment_times_s must give {self.n_segments} times, got shape {times.shape}"
            )
        outside = ~((times >= MIN_SEGMENT_TIME_S) & (times <= MAX_SEGMENT_TIME_S))
        if np.any(outside):
            k = int(np.argmax(outside))
            raise DeltaOCPError(
                f"segment_times_s[{k}] must be in [{MIN_SEGMENT_TIME_S:g}, "
                f"{MAX_SEGMENT_TIME_S:g}] s, got {float(times[k])!r}"
            )
        return times

    @property
    def n_segments(self) -> int:
        """Number of segment times n."""
        return len(self.degrees)

    @property
    def lower_bounds_s(self) -> np.ndarray:
        """Lower bound of each segment time, shape (n,)."""
        return np.full(self.n_segments, self.time_bounds_s[0])

    @property
    def upper_bounds_s(self) -> np.ndarray:
        """Upper bound of each segment time, shape (n,)."""
        return np.full(self.n_segments, self.time_bounds_s[1])

    def spline(self, segment_times_s) -> JointSpline:
        """Return the joint spline for one time vector (n,)."""
        free = self.free_coefficients(np.atleast_2d(self.validate_times(segment_times_s)))
        return fit_spline(
            self.knots_rad, segment_times_s, self.degrees, None if free is None else free[0]
        )

    def evaluate(
        self, segment_times_s, *, joint_range: bool = True, unlimited_peaks: bool = True
    ) -> SwarmEvaluation:
        """Return total time and exact feasibility for a batch (B, n) of time vectors.

        ``check.max_violation`` covers the rate limits and the joint range over the
        motion, so a swarm sees both; ``check.feasible`` is the in-loop rule
        (max_violation <= 0). The verdict reported for an answer is :meth:`certify`'s.
        ``joint_range=False`` leaves the range out (``max_violation`` is then the rates'
        alone, the peaks and ratios unchanged): for callers that only need the rate
        ratios, such as the exact time scaling, which cannot change the path.
        ``unlimited_peaks=False`` leaves the peaks of derivatives without a limit NaN
        (the check is the same bit for bit): for loops that read only the check.
        """
        times = validate_segment_times(segment_times_s, self.n_segments)
        free = self.free_coefficients(times)
        coefficients = self.family.coefficients(times, self._prepared_knots, free)
        orders = ORDERS if unlimited_peaks else self.limits.active_orders
        peaks = exact_peaks(coefficients, times, orders)
        range_violation = (
            joint_range_violation(coefficients, self.geometry.joint_limits_rad)
            if joint_range
            else None
        )
        check = check_limits(peaks, self.limits, joint_range_violation=range_violation)
        return SwarmEvaluation(times.sum(axis=1), check, peaks)

    def certify(self, trajectory, segment_times_s=None) -> Certificate:
        """Return the exact certificate of a motion (see :func:`delta_ocp.check.certify`)."""
        return certify(self, trajectory, segment_times_s)


def validate_time_bounds(bounds) -> tuple[float, float]:
    """Return (lower, upper) as floats; raise unless MIN <= lower < upper <= MAX (s)."""
    try:
        lower, upper = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise DeltaOCPError(f"time_bounds_s must be (lower, upper), got {bounds!r}") from None
    if not (np.isfinite(lower) and lower > 0.0):
        raise DeltaOCPError(f"time_bounds_s lower must be finite and > 0, got {lower!r}")
    if not (np.isfinite(upper) and upper > lower):
        raise DeltaOCPError(
            f"time_bounds_s upper must be finite and > lower ({lower:g}), got {upper!r}"
        )
    if not (MIN_SEGMENT_TIME_S <= lower and upper <= MAX_SEGMENT_TIME_S):
        raise DeltaOCPError(
            f"time_bounds_s must lie in [{MIN_SEGMENT_TIME_S:g}, {MAX_SEGMENT_TIME_S:g}] s, "
            f"got [{lower!r}, {upper!r}]"
        )
    return lower, upper


def paper_problem(
    *,
    max_velocity_rad_s: float = 10.0,
    max_acceleration_rad_s2: float | None = None,
    time_bounds_s: tuple[float, float] = (0.05, 0.1),
) -> SegmentTimeProblem:
    """Return the paper's 4-3-3-4 problem as docs/paper.md reads it.

    That is 10 rad/s and t_i in [0.05, 0.1] s.
    """
    return SegmentTimeProblem(
        key_points_mm=np.array(PAPER_KEY_POINTS_MM),
        limits=KinematicLimits(max_velocity_rad_s, max_acceleration_rad_s2),
        time_bounds_s=time_bounds_s,
    )
