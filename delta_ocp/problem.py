"""The segment-time problem: one frozen record every solver takes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .check.certificate import Certificate, certify
from .check.joint_range import joint_range_violation
from .check.limits import KinematicLimits, LimitCheck, check_limits
from .check.peaks import SplinePeaks, exact_peaks
from .errors import DeltaOCPError
from .robot.geometry import PAPER_GEOMETRY, DeltaGeometry
from .robot.kinematics import inverse_kinematics
from .tasks.gate_path import PAPER_KEY_POINTS_MM
from .trajectory.spline import JointSpline, fit_spline, validate_segment_times
from .trajectory.spline_system import DEFAULT_DEGREES, solve_coefficients, spline_structure

__all__ = ["SegmentTimeProblem", "SwarmEvaluation", "paper_problem"]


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
    """

    key_points_mm: np.ndarray
    limits: KinematicLimits
    time_bounds_s: tuple[float, float] = (0.05, 0.1)
    degrees: tuple[int, ...] = DEFAULT_DEGREES
    geometry: DeltaGeometry = PAPER_GEOMETRY
    knots_rad: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        structure = spline_structure(tuple(self.degrees))
        object.__setattr__(self, "degrees", structure.degrees)
        points = np.array(self.key_points_mm, dtype=float)
        if points.shape != (structure.n_segments + 1, 3):
            raise DeltaOCPError(
                f"key_points_mm must have shape ({structure.n_segments + 1}, 3) for degrees "
                f"{'-'.join(map(str, structure.degrees))}, got {points.shape}"
            )
        knots = inverse_kinematics(points, self.geometry)  # raises on unreachable / limits
        lower, upper = (float(v) for v in self.time_bounds_s)
        if not (np.isfinite(lower) and lower > 0.0):
            raise DeltaOCPError(f"time_bounds_s lower must be finite and > 0, got {lower!r}")
        if not (np.isfinite(upper) and upper > lower):
            raise DeltaOCPError(
                f"time_bounds_s upper must be finite and > lower ({lower:g}), got {upper!r}"
            )
        if not isinstance(self.limits, KinematicLimits):
            raise DeltaOCPError(f"limits must be a KinematicLimits, got {type(self.limits)}")
        for array in (points, knots):
            array.setflags(write=False)
        object.__setattr__(self, "key_points_mm", points)
        object.__setattr__(self, "time_bounds_s", (lower, upper))
        object.__setattr__(self, "knots_rad", knots)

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
        return fit_spline(self.knots_rad, segment_times_s, self.degrees)

    def evaluate(self, segment_times_s) -> SwarmEvaluation:
        """Return total time and exact feasibility for a batch (B, n) of time vectors.

        ``check.max_violation`` covers the rate limits and the joint range over the
        motion, so a swarm sees both; ``check.feasible`` is the in-loop rule
        (max_violation <= 0). The verdict reported for an answer is :meth:`certify`'s.
        """
        times = validate_segment_times(segment_times_s, self.n_segments)
        coefficients = solve_coefficients(times, self.knots_rad, self.degrees)
        peaks = exact_peaks(coefficients, times)
        range_violation = joint_range_violation(coefficients, self.geometry.joint_limits_rad)
        check = check_limits(peaks, self.limits, joint_range_violation=range_violation)
        return SwarmEvaluation(times.sum(axis=1), check, peaks)

    def certify(self, trajectory, segment_times_s=None) -> Certificate:
        """Return the exact certificate of a motion (see :func:`delta_ocp.check.certify`)."""
        return certify(self, trajectory, segment_times_s)


def paper_problem(
    *,
    max_velocity_rad_s: float = 10.0,
    max_acceleration_rad_s2: float | None = None,
    time_bounds_s: tuple[float, float] = (0.05, 0.1),
) -> SegmentTimeProblem:
    """Return the paper's 4-3-3-4 problem as docs/paper.md reads it (10 rad/s, 0.05..0.1 s)."""
    return SegmentTimeProblem(
        key_points_mm=np.array(PAPER_KEY_POINTS_MM),
        limits=KinematicLimits(max_velocity_rad_s, max_acceleration_rad_s2),
        time_bounds_s=time_bounds_s,
    )
