"""Polynomial helpers shared by the trajectory maths, the exact checker and the NLPs.

Coefficients are stored lowest power first along the last axis ("powers last"):
``coeffs[..., m]`` multiplies ``s**m``. Every derivative, evaluation and root
computation of the project goes through this module, so there is one falling
factorial, one Horner scheme and one rule for a vanishing leading coefficient.
"""

from __future__ import annotations

from math import perm

import numpy as np

__all__ = [
    "companion_candidates",
    "companion_roots",
    "critical_points",
    "derivative",
    "derivative_matrix",
    "derivative_row",
    "falling_factorial",
    "horner",
    "polynomial_abs_max",
    "polynomial_extremes",
    "regularised_leading",
    "safe_divide",
]

#: Relative size below which a leading coefficient counts as zero (the degree drops).
DEGENERATE_LEAD = 1e-14


def falling_factorial(m: int, order: int) -> int:
    """Return m (m - 1) ... (m - order + 1): the factor of s^(m - order) in d^order s^m."""
    return perm(m, order) if order <= m else 0


def derivative(coeffs: np.ndarray, order: int = 1) -> np.ndarray:
    """Return the coefficients of d^order p/ds^order, shape (..., D+1-order), powers last."""
    degree = coeffs.shape[-1] - 1
    if order > degree:
        return np.zeros(coeffs.shape[:-1] + (1,))
    falling = np.array([falling_factorial(m, order) for m in range(order, degree + 1)], float)
    return coeffs[..., order:] * falling


def derivative_matrix(degree: int, order: int) -> np.ndarray:
    """Return F (D + 1 - order, D + 1): ``F @ c`` are the coefficients of d^order p / ds^order."""
    matrix = np.zeros((max(degree + 1 - order, 0), degree + 1))
    for m in range(order, degree + 1):
        matrix[m - order, m] = falling_factorial(m, order)
    return matrix


def derivative_row(degree: int, order: int, s: float) -> np.ndarray:
    """Return the row r (D + 1,) with ``r @ c = p^(order)(s)`` for a polynomial of this degree."""
    row = np.zeros(degree + 1)
    for m in range(order, degree + 1):
        row[m] = falling_factorial(m, order) * s ** (m - order)
    return row


def horner(coeffs: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Return p(s) for coeffs (..., D+1) (powers last) at points s (..., K) -> (..., K)."""
    value = coeffs[..., -1:] * np.ones_like(s)
    for m in range(coeffs.shape[-1] - 2, -1, -1):
        value = value * s + coeffs[..., m : m + 1]
    return value


def safe_divide(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """Return numerator / denominator, with 0 where the denominator vanishes.

    Dividing by inf where the denominator is 0 yields 0: for root candidates on
    [0, 1] that is an end point, a harmless candidate.
    """
    return numerator / np.where(denominator != 0.0, denominator, np.inf)


def regularised_leading(coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (lead, degenerate) for polynomials (..., D + 1): the one vanishing-lead rule.

    A leading coefficient below ``DEGENERATE_LEAD`` times the largest coefficient is
    replaced by that tiny value (keeping its sign): the companion matrix then has one
    huge spurious root and the true ones. ``degenerate`` marks where this happened.
    """
    lead = coeffs[..., -1]
    scale = np.max(np.abs(coeffs), axis=-1)
    tiny = np.where(scale > 0.0, scale, 1.0) * DEGENERATE_LEAD
    degenerate = np.abs(lead) <= tiny
    return np.where(degenerate, np.where(lead < 0.0, -tiny, tiny), lead), degenerate


def companion_roots(coeffs: np.ndarray, lead: np.ndarray | None = None) -> np.ndarray:
    """Return the complex roots (..., D) of polynomials (..., D + 1), powers last.

    ``lead`` (...) stands in for the leading coefficient; by default the one of
    :func:`regularised_leading`.
    """
    if lead is None:
        lead, _ = regularised_leading(coeffs)
    degree = coeffs.shape[-1] - 1
    companion = np.zeros((*coeffs.shape[:-1], degree, degree))
    companion[..., 1:, :-1] = np.eye(degree - 1)
    companion[..., :, -1] = -coeffs[..., :-1] / lead[..., None]
    return np.linalg.eigvals(companion)


def critical_points(coeffs: np.ndarray) -> np.ndarray:
    """Return candidate s in [0, 1], shape (..., K), containing every real root in [0, 1].

    ``coeffs`` (..., D+1), powers last; a vanishing leading coefficient is allowed.
    The end points 0 and 1 are always among the candidates. Extra candidates inside
    [0, 1] can only lower-bound a maximum taken over them, so adding them is safe;
    what must never happen is missing a real root, and every one is included.
    """
    degree = coeffs.shape[-1] - 1
    shape = coeffs.shape[:-1]
    parts = [np.zeros(shape + (1,)), np.ones(shape + (1,))]
    if degree == 1:
        parts.append(safe_divide(-coeffs[..., :1], coeffs[..., 1:2]))
    elif degree == 2:
        parts.append(_quadratic_candidates(coeffs[..., 0], coeffs[..., 1], coeffs[..., 2]))
    elif degree >= 3:
        parts.append(companion_candidates(coeffs))
    return np.clip(np.concatenate(parts, axis=-1), 0.0, 1.0)


def _quadratic_candidates(c0, c1, c2) -> np.ndarray:
    """Real roots of c2 s^2 + c1 s + c0 (stable form), the vertex, and the root if c2 = 0."""
    sqrt_disc = np.sqrt(np.maximum(c1 * c1 - 4.0 * c2 * c0, 0.0))
    q = -0.5 * (c1 + np.copysign(sqrt_disc, c1))
    return np.stack(
        [
            safe_divide(q, c2),
            safe_divide(c0, q),
            safe_divide(-c1, 2.0 * c2),
            safe_divide(-c0, c1),
        ],
        axis=-1,
    )


def companion_candidates(coeffs: np.ndarray, newton_steps: int = 3) -> np.ndarray:
    """Real parts of all roots (companion matrix, Newton-polished) and the lower-degree roots.

    Where the leading coefficient vanishes the spurious huge root is clipped away and
    the roots of the truncated polynomial are added too, exact when the lead is 0.
    """
    roots = np.clip(np.real(companion_roots(coeffs)), -1.0, 2.0)
    slope = derivative(coeffs)
    for _ in range(newton_steps):
        step = safe_divide(horner(coeffs, roots), horner(slope, roots))
        roots = np.clip(roots - step, -1.0, 2.0)
    return np.concatenate([roots, critical_points(coeffs[..., :-1])], axis=-1)


def polynomial_abs_max(coeffs: np.ndarray) -> np.ndarray:
    """Return max over s in [0, 1] of |p(s)|, coeffs (..., D+1) powers last -> (...)."""
    if coeffs.shape[-1] == 1:
        return np.abs(coeffs[..., 0])
    candidates = critical_points(derivative(coeffs))
    return np.max(np.abs(horner(coeffs, candidates)), axis=-1)


def polynomial_extremes(coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (min, max) over s in [0, 1] of p(s), each (...), from coeffs (..., D+1)."""
    if coeffs.shape[-1] == 1:
        return coeffs[..., 0], coeffs[..., 0]
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        candidates = critical_points(derivative(coeffs))
    values = horner(coeffs, candidates)
    return values.min(axis=-1), values.max(axis=-1)
