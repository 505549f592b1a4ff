"""A clearance requirement: over part of the path the effector stays beyond an obstacle plane.

The gate path exists to clear an obstacle between pick and place. The requirement is a
half-space: between key points ``first_key_point`` and ``last_key_point`` (default: the
two lift points, i.e. every segment but the first and the last) the effector centre p
must satisfy

    (p - point_mm) . normal >= 0,

with ``normal`` a unit vector pointing to the free side. Its *margin* is the least
value of that signed distance over the span (mm; negative: the plane is crossed).
Solvers that support it (``ipopt_nlp``, ``ocp``) impose it through the symbolic
forward kinematics at their transcription points; every result's margin is then
measured densely (:mod:`delta_ocp.analysis.cartesian`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DeltaOCPError

__all__ = ["ClearancePlane"]


@dataclass(frozen=True)
class ClearancePlane:
    """Half-space (p - point_mm) . normal >= 0 required between two key points (indices).

    ``last_key_point`` None means n - 1 (the place-side lift point); ``normal`` is
    normalised on construction.
    """

    point_mm: tuple[float, float, float]
    normal: tuple[float, float, float]
    first_key_point: int = 1
    last_key_point: int | None = None

    def __post_init__(self) -> None:
        point = np.asarray(self.point_mm, dtype=float)
        normal = np.asarray(self.normal, dtype=float)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise DeltaOCPError(
                f"clearance point_mm must be 3 finite numbers, got {self.point_mm!r}"
            )
        length = float(np.linalg.norm(normal)) if normal.shape == (3,) else 0.0
        if not (np.isfinite(length) and length > 0.0):
            raise DeltaOCPError(
                f"clearance normal must be a non-zero 3-vector, got {self.normal!r}"
            )
        object.__setattr__(self, "point_mm", tuple(float(v) for v in point))
        object.__setattr__(self, "normal", tuple(float(v) for v in normal / length))

    def segments(self, n_segments: int) -> range:
        """The indices of the segments the requirement covers (validated against n)."""
        last = n_segments - 1 if self.last_key_point is None else int(self.last_key_point)
        first = int(self.first_key_point)
        if not 0 <= first < last <= n_segments:
            raise DeltaOCPError(
                f"clearance key points must satisfy 0 <= first < last <= {n_segments}, "
                f"got first {first}, last {last}"
            )
        return range(first, last)

    def signed_distance_mm(self, points_mm) -> np.ndarray:
        """(p - point) . normal for points (..., 3), mm; >= 0 on the free side."""
        return (np.asarray(points_mm, dtype=float) - np.asarray(self.point_mm)) @ np.asarray(
            self.normal
        )
