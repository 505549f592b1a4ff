"""Kinematic limits and the one exact feasibility check every solver and table uses."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import DeltaOCPError
from .peaks import SplinePeaks

__all__ = [
    "MAX_LIMIT",
    "MIN_LIMIT",
    "KinematicLimits",
    "LimitCheck",
    "check_limits",
    "violation_ratios",
]

#: Validated range of every limit, in its own unit (rad/s, rad/s^2, rad/s^3). With segment
#: times in [1e-3, 1e3] s the peaks stay within ~1e-12..1e12, so peak / limit neither
#: overflows nor underflows (1e-308 rad/s made the ratio inf and "feasible" meaningless).
MIN_LIMIT = 1e-6
MAX_LIMIT = 1e12


def _limit_array(name: str, value, n_joints: int) -> np.ndarray | None:
    if value is None:
        return None
    try:
        array = np.broadcast_to(np.asarray(value, dtype=float), (n_joints,)).copy()
    except (TypeError, ValueError):
        raise DeltaOCPError(
            f"{name} must be a number or {n_joints} numbers, got {value!r}"
        ) from None
    if not np.all((array >= MIN_LIMIT) & (array <= MAX_LIMIT)):
        raise DeltaOCPError(
            f"{name} must be finite and > 0, in [{MIN_LIMIT:g}, {MAX_LIMIT:g}], "
            f"got {np.asarray(value).tolist()}"
        )
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class KinematicLimits:
    """Per-joint limits on |velocity|, |acceleration|, |jerk| (None = not limited).

    Scalars apply to every joint; arrays give one value per joint.
    """

    max_velocity_rad_s: float | np.ndarray
    max_acceleration_rad_s2: float | np.ndarray | None = None
    max_jerk_rad_s3: float | np.ndarray | None = None
    n_joints: int = 3

    def __post_init__(self) -> None:
        integral = isinstance(self.n_joints, numbers.Integral) and not isinstance(
            self.n_joints, bool
        )
        if not (integral and self.n_joints >= 1):
            raise DeltaOCPError(f"n_joints must be an integer >= 1, got {self.n_joints!r}")
        if self.max_velocity_rad_s is None:
            raise DeltaOCPError("max_velocity_rad_s is required, got None")
        for name in ("max_velocity_rad_s", "max_acceleration_rad_s2", "max_jerk_rad_s3"):
            object.__setattr__(self, name, _limit_array(name, getattr(self, name), self.n_joints))

    def by_order(self, order: int) -> np.ndarray | None:
        """Return the limit on derivative ``order`` (1, 2, 3), or None."""
        return (self.max_velocity_rad_s, self.max_acceleration_rad_s2, self.max_jerk_rad_s3)[
            order - 1
        ]

    @property
    def active_orders(self) -> tuple[int, ...]:
        """Derivative orders that carry a limit."""
        return tuple(k for k in (1, 2, 3) if self.by_order(k) is not None)


@dataclass(frozen=True)
class LimitCheck:
    """Exact check of a batch of splines against limits.

    Attributes
    ----------
    velocity_ratio, acceleration_ratio, jerk_ratio : ndarray (B,)
        max over segments and joints of peak / limit (NaN where not limited).
    max_violation : ndarray (B,)
        max over the limited orders of ratio - 1 (and the joint range violation when
        given); <= 0 means feasible.
    feasible : ndarray of bool (B,)
    joint_range_violation : ndarray (B,) or None
        Excess of the joint angles over the range / range width, when checked.
    """

    velocity_ratio: np.ndarray
    acceleration_ratio: np.ndarray
    jerk_ratio: np.ndarray
    max_violation: np.ndarray
    feasible: np.ndarray
    joint_range_violation: np.ndarray | None = None


def violation_ratios(peaks: SplinePeaks, limits: KinematicLimits) -> dict[int, np.ndarray]:
    """Return {order: peak / limit - 1} for the limited orders, each shaped like the peaks."""
    return {k: peaks.by_order(k) / limits.by_order(k) - 1.0 for k in limits.active_orders}


def check_limits(
    peaks: SplinePeaks,
    limits: KinematicLimits,
    *,
    tolerance: float = 0.0,
    joint_range_violation: np.ndarray | None = None,
) -> LimitCheck:
    """Return the exact feasibility of each spline in the batch (peaks of shape (B, n, J)).

    Peaks of one spline, shape (n, J) (``JointSpline.peaks()``), are checked as a
    batch of one. ``tolerance`` is the relative excess accepted as feasible (e.g. 1e-9).
    """
    if peaks.velocity_rad_s.ndim == 2:
        arrays = (peaks.velocity_rad_s, peaks.acceleration_rad_s2, peaks.jerk_rad_s3)
        peaks = SplinePeaks(*(np.asarray(a)[None] for a in arrays))
    batch = peaks.velocity_rad_s.shape[0]
    ratios = {}
    for order in (1, 2, 3):
        limit = limits.by_order(order)
        ratios[order] = (
            np.max(peaks.by_order(order) / limit, axis=(-2, -1))
            if limit is not None
            else np.full(batch, np.nan)
        )
    max_violation = np.max(np.stack([ratios[k] for k in limits.active_orders]), axis=0) - 1.0
    if joint_range_violation is not None:
        max_violation = np.maximum(max_violation, joint_range_violation)
    return LimitCheck(
        ratios[1],
        ratios[2],
        ratios[3],
        max_violation,
        max_violation <= tolerance,
        joint_range_violation,
    )
