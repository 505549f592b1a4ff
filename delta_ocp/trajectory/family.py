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
from .polynomial import falling_factorial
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

    def derivative_gram(self, segment_times_s, order: int = 3) -> np.ndarray:
        """Return H(t) (B, N, N) with a^T H a = integral of (d^r q / dt^r)^2 dt, r = order.

        Piece k in normalised time: q^(r) = p_k^(r)(s) / t_k^r and dt = t_k ds, so its
        share is t_k^(1 - 2r) c_k^T G c_k with G_ml = (m)_r (l)_r / (m + l - 2r + 1).
        """
        times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))
        offsets = self.structure.offsets
        gram = np.zeros((times.shape[0], offsets[-1], offsets[-1]))
        for k, degree in enumerate(self.degrees):
            block = _monomial_gram(degree, int(order))
            span = slice(offsets[k], offsets[k + 1])
            gram[:, span, span] = block[None] * times[:, k, None, None] ** (1 - 2 * order)
        return gram

    def minimum_jerk_free(self, segment_times_s, knots_rad, order: int = 3) -> np.ndarray:
        """Return the free coordinates z (B, n_free, J) minimising the integrated squared jerk.

        With a = a_p + Z z the cost (a_p + Z z)^T H (a_p + Z z) is a convex quadratic in
        z (positive definite: a null-space direction of zero jerk would be piecewise
        quadratic, at rest at the start and zero at every knot, hence zero), so its
        minimiser solves (Z^T H Z) z = -Z^T H a_p, per time vector and joint, batched.
        ``order`` 1 or 2 minimises the integrated squared velocity or acceleration instead.
        """
        times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))
        if self.n_free == 0:
            knots = np.asarray(getattr(knots_rad, "knots_rad", knots_rad), dtype=float)
            return np.zeros((times.shape[0], 0, knots.shape[-1]))
        knots = np.asarray(knots_rad, dtype=float)
        pinv, basis = self.null_space(times)
        particular = pinv @ (self.structure.select @ knots)  # (B, N, J)
        gram = self.derivative_gram(times, order)
        reduced = np.swapaxes(basis, 1, 2) @ gram @ basis  # (B, F, F)
        return np.linalg.solve(reduced, -(np.swapaxes(basis, 1, 2) @ gram @ particular))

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


@lru_cache(maxsize=64)
def _monomial_gram(degree: int, order: int) -> np.ndarray:
    """G (d + 1, d + 1): integral over [0, 1] of (s^m)^(r) (s^l)^(r) ds, r = order."""
    powers = np.arange(degree + 1)
    falling = np.array([falling_factorial(int(m), order) for m in powers], dtype=float)
    exponent = powers[:, None] + powers[None, :] - 2 * order + 1
    active = (powers >= order)[:, None] & (powers >= order)[None, :]
    gram = np.zeros((degree + 1, degree + 1))
    gram[active] = (np.outer(falling, falling) / np.where(active, exponent, 1))[active]
    gram.setflags(write=False)
    return gram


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
