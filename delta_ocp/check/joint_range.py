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
    [lower, upper]; the value is exact wherever it is > -1e-3, and elsewhere an upper
    bound from the Bernstein hull (still negative: the motion stays inside).
    """
    lower, upper = (float(v) for v in joint_limits_rad)
    width = upper - lower
    coefficients = np.asarray(coefficients, dtype=float)
    degree = coefficients.shape[2] - 1
    hull = np.einsum("im,bpmj->bpij", bernstein_matrix(degree), coefficients)
    low, high = hull.min(axis=2), hull.max(axis=2)  # (B, P, J), bounds of the angle
    excess = np.maximum(lower - low, high - upper) / width
    close = excess > -1e-3
    if np.any(close):
        b, p, j = np.nonzero(close)
        exact_low, exact_high = polynomial_extremes(coefficients[b, p, :, j])
        excess[b, p, j] = np.maximum(lower - exact_low, exact_high - upper) / width
    return excess.max(axis=(1, 2))
