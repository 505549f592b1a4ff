"""Gate-shaped pick-and-place paths: the Cartesian key points the spline passes through."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DeltaOCPError

__all__ = ["PAPER_KEY_POINTS_MM", "GatePath", "gate_path"]

#: The paper's key points in path order h0, h1, h4, h2, h3 (Section 3.2), mm.
PAPER_KEY_POINTS_MM = (
    (-400.0, -300.0, 750.0),
    (-400.0, -300.0, 800.0),
    (-100.0, -50.0, 850.0),
    (200.0, 200.0, 800.0),
    (200.0, 200.0, 750.0),
)


@dataclass(frozen=True)
class GatePath:
    """Key points of a gate path in path order, shape (n + 1, 3), mm.

    For the paper's 4-3-3-4 path these are h0 (pick), h1 (lifted), h4 (mid),
    h2 (above place), h3 (place); for 4-3-4, h0, h1, h2, h3.
    """

    points_mm: np.ndarray

    def __post_init__(self) -> None:
        points = np.array(self.points_mm, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 2:
            raise DeltaOCPError(
                f"points_mm must have shape (n + 1, 3) with n >= 1, got {np.shape(self.points_mm)}"
            )
        if not np.all(np.isfinite(points)):
            bad = int(np.argwhere(~np.isfinite(points))[0][0])
            raise DeltaOCPError(f"points_mm[{bad}] is not finite: {points[bad].tolist()}")
        if np.any(np.all(np.diff(points, axis=0) == 0.0, axis=1)):
            bad = int(np.argmax(np.all(np.diff(points, axis=0) == 0.0, axis=1)))
            raise DeltaOCPError(
                f"points_mm[{bad}] and points_mm[{bad + 1}] coincide: {points[bad].tolist()}"
            )
        points.setflags(write=False)
        object.__setattr__(self, "points_mm", points)

    @property
    def n_segments(self) -> int:
        """Number of segments between consecutive key points."""
        return self.points_mm.shape[0] - 1


def gate_path(
    pick_mm,
    place_mm,
    lift_mm: float,
    *,
    mid_mm=None,
    mid_lift_mm: float | None = None,
    with_mid_point: bool = True,
) -> GatePath:
    """Return the gate path pick -> lifted pick -> [mid] -> above place -> place.

    ``lift_mm`` is added to z at both ends (the paper lifts by +50 mm: z grows
    along the lift). The mid point defaults to the horizontal midpoint of the two
    lifted points raised by ``mid_lift_mm`` (default: ``lift_mm``); pass
    ``mid_mm`` to place it explicitly, or ``with_mid_point=False`` for the
    three-segment path of a 4-3-4 spline.
    """
    pick = np.asarray(pick_mm, dtype=float)
    place = np.asarray(place_mm, dtype=float)
    for name, value in (("pick_mm", pick), ("place_mm", place)):
        if value.shape != (3,) or not np.all(np.isfinite(value)):
            raise DeltaOCPError(f"{name} must be 3 finite coordinates, got {value.tolist()}")
    if not (np.isfinite(lift_mm) and lift_mm != 0.0):
        raise DeltaOCPError(f"lift_mm must be finite and non-zero, got {lift_mm!r}")
    lift = np.array([0.0, 0.0, lift_mm])
    above_pick, above_place = pick + lift, place + lift
    if not with_mid_point:
        return GatePath(np.stack([pick, above_pick, above_place, place]))
    if mid_mm is None:
        rise = lift_mm if mid_lift_mm is None else mid_lift_mm
        mid = (above_pick + above_place) / 2.0 + np.array([0.0, 0.0, rise])
    else:
        mid = np.asarray(mid_mm, dtype=float)
    return GatePath(np.stack([pick, above_pick, mid, above_place, place]))
