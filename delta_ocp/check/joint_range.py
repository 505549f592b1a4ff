"""Exact joint-angle extremes of polynomial pieces against the joint range.

A polynomial on [0, 1] lies inside the hull of its Bernstein coefficients, so a
piece whose Bernstein coefficients are all inside the range cannot leave it:
one matrix product screens a whole swarm, and only the pieces whose hull
crosses a limit get the exact extremes (end points and real roots of q').
"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np

from ..trajectory.polynomial import polynomial_extremes

__all__ = ["bernstein_matrix", "joint_range_violation"]


@lru_cache(maxsize=16)
def bernstein_matrix(degree: int) -> np.ndarray:
    """Return M (D + 1, D + 1) with Bernstein coefficients = M @ power coefficients (on [0, 1])."""
    matrix = np.zeros((degree + 1, degree + 1))
    for i in range(degree + 1):
        for m in range(i + 1):
            matrix[i, m] = comb(i, m) / comb(degree, m)
    matrix.setflags(write=False)
    return matrix


def joint_range_violation(coefficients: np.ndarray, joint_limits_rad) -> np.ndarray:
    """Return max over pieces and joints of the range excess / range width, shape (B,).

    ``coefficients`` (B, P, D + 1, J), normalised. Positive where some angle leaves
    [lower, upper]. The value is exact wherever a piece's Bernstein hull crosses a
    limit; elsewhere it is the hull's bound, which is negative (the motion provably
    stays inside), so the verdict and every positive value are exact. The
    certificate computes the exact extremes of every piece.
    """
    lower, upper = (float(v) for v in joint_limits_rad)
    width = upper - lower
    coefficients = np.asarray(coefficients, dtype=float)
    batch, pieces, size, joints = coefficients.shape
    # Powers first, one column per polynomial: a free view of the condensed solve's
    # output, and one small matrix product gives every Bernstein hull at once.
    flat = coefficients.transpose(2, 0, 1, 3).reshape(size, -1)
    hull = bernstein_matrix(size - 1) @ flat
    excess = np.maximum(lower - hull.min(axis=0), hull.max(axis=0) - upper)
    excess /= width
    close = np.flatnonzero(excess > 0.0)  # only a hull that crosses a limit needs roots
    if close.size:
        # The certificate's own routine, so the swarm and the verdict see the same extremes.
        exact_low, exact_high = polynomial_extremes(flat[:, close].T)
        excess[close] = np.maximum(lower - exact_low, exact_high - upper) / width
    return excess.reshape(batch, pieces * joints).max(axis=1)
