"""Trajectory families: degree sequences, with or without free coefficients.

A family with N = sum(d + 1) unknowns per joint and m = 4 n + 2 conditions
(rest at both ends, knot positions, C2 at interior knots) has N - m free
coefficients. Square families (4-3-3-4, 4-3-4, 3-5-3) have none and are solved
by :func:`~delta_ocp.trajectory.spline_system.solve_coefficients`; richer ones
(4-4-4-4, 4-5-5-4, 5-5-5-5) are parameterised by the null space of A(t):

    a = a_p(t) + Z(t) z,     A(t) a_p = S q,   A(t) Z = 0,

with a_p the minimum-norm particular solution and Z an orthonormal basis of the
null space (SVD of A(t)), so every z in R^{N - m} per joint gives a spline meeting
every condition. Who chooses z is the solver's business: the NLP treats the
coefficients as decision variables directly, a swarm uses ``free = None`` (z = 0,
the minimum-norm member) unless it carries z itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..errors import DegreeSequenceError
from .spline_system import (
    SplineStructure,
    condition_rows,
    n_conditions,
    parse_degrees,
    solve_coefficients,
    spline_structure,
    unflatten_coefficients,
)

__all__ = ["SplineFamily", "spline_family"]


@dataclass(frozen=True)
class SplineFamily:
    """One degree sequence and how its coefficients follow from times, knots and free values."""

    degrees: tuple[int, ...]

    @cached_property
    def structure(self) -> SplineStructure:
        """The condition rows (square for families without free coefficients)."""
        if self.n_free == 0:
            return spline_structure(self.degrees)
        return condition_rows(self.degrees)

    @property
    def name(self) -> str:
        """E.g. ``"4-3-3-4"``."""
        return "-".join(map(str, self.degrees))

    @property
    def n_segments(self) -> int:
        """Number of segments n."""
        return len(self.degrees)

    @property
    def n_free(self) -> int:
        """Free coefficients per joint, N - m."""
        return sum(d + 1 for d in self.degrees) - n_conditions(len(self.degrees))

    def null_space(self, segment_times_s) -> tuple[np.ndarray, np.ndarray]:
        """Return (pseudo-inverse (B, N, m), null-space basis (B, N, n_free)) of A(t)."""
        matrix = self.structure.matrix(segment_times_s)
        u, sigma, vt = np.linalg.svd(matrix, full_matrices=True)
        m = self.structure.n_conditions
        if np.any(sigma[:, -1] <= 1e-12 * sigma[:, 0]):
            raise DegreeSequenceError(f"family {self.name}: conditions are rank deficient")
        pinv = np.swapaxes(vt[:, :m], 1, 2) @ (np.swapaxes(u, 1, 2) / sigma[:, :, None])
        return pinv, np.swapaxes(vt[:, m:], 1, 2)

    def coefficients(self, segment_times_s, knots_rad, free=None) -> np.ndarray:
        """Return normalised coefficients (B, n, D + 1, J) meeting every condition.

        ``free`` (B, n_free, J) are the null-space coordinates z (None: z = 0, the
        minimum-norm member). Square families reject a non-empty one and accept
        :class:`~delta_ocp.trajectory.spline_system.PreparedKnots` as ``knots_rad``.
        """
        times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))
        if self.n_free == 0:
            if free is not None and np.size(free):
                raise DegreeSequenceError(f"family {self.name} has no free coefficients")
            return solve_coefficients(times, knots_rad, self.degrees)  # may be PreparedKnots
        knots = np.asarray(knots_rad, dtype=float)
        pinv, basis = self.null_space(times)
        flat = pinv @ (self.structure.select @ knots)  # (B, N, J)
        if free is not None:
            z = np.broadcast_to(
                np.asarray(free, dtype=float), (times.shape[0], self.n_free, knots.shape[1])
            )
            flat = flat + basis @ z
        return unflatten_coefficients(flat, self.structure)


def spline_family(degrees) -> SplineFamily:
    """Return the validated family of ``degrees`` (fewer unknowns than conditions: an error)."""
    return _cached_family(parse_degrees(degrees))


@lru_cache(maxsize=64)
def _cached_family(degrees: tuple[int, ...]) -> SplineFamily:
    family = SplineFamily(degrees)
    if family.n_free < 0:
        raise DegreeSequenceError(
            f"degree sequence {family.name} has {-family.n_free} condition(s) more than "
            f"unknowns; use e.g. 4-3-3-4, 4-3-4, 3-5-3 or a richer family such as 4-4-4-4"
        )
    return family
