"""Exact peaks of |velocity|, |acceleration| and |jerk| of piecewise polynomials.

No sampling: on each segment the maximum of |p^(r)| over s in [0, 1] is taken
over the end points and the real roots, inside the segment, of p^(r+1). Roots
of degree <= 2 come in closed form, higher ones from companion-matrix
eigenvalues polished by Newton steps. Extra candidate points inside [0, 1]
(the vertex of a quadratic, the real part of a complex pair, a clipped root)
can only lower-bound the maximum, so adding them is always safe; what must
never happen is missing a real root in [0, 1], and every one is included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SplinePeaks", "exact_peaks", "polynomial_abs_max"]

#: Derivative orders reported: 1 velocity, 2 acceleration, 3 jerk.
ORDERS = (1, 2, 3)


@dataclass(frozen=True)
class SplinePeaks:
    """Exact maxima over each segment, arrays of shape (B, n, J) (or (n, J) for one spline).

    Attributes
    ----------
    velocity_rad_s, acceleration_rad_s2, jerk_rad_s3 : ndarray
    """

    velocity_rad_s: np.ndarray
    acceleration_rad_s2: np.ndarray
    jerk_rad_s3: np.ndarray

    def by_order(self, order: int) -> np.ndarray:
        """Return the peaks of derivative ``order`` (1 velocity, 2 acceleration, 3 jerk)."""
        return (self.velocity_rad_s, self.acceleration_rad_s2, self.jerk_rad_s3)[order - 1]

    def squeeze(self) -> SplinePeaks:
        """Return the peaks of a batch of one without its batch axis."""
        return SplinePeaks(self.velocity_rad_s[0], self.acceleration_rad_s2[0], self.jerk_rad_s3[0])


def derivative(coeffs: np.ndarray, order: int = 1) -> np.ndarray:
    """Return the coefficients of d^order p/ds^order, shape (..., D+1-order), powers last."""
    degree = coeffs.shape[-1] - 1
    if order > degree:
        return np.zeros(coeffs.shape[:-1] + (1,))
    powers = np.arange(order, degree + 1)
    falling = np.ones(len(powers))
    for k in range(order):
        falling *= powers - k
    return coeffs[..., order:] * falling


def horner(coeffs: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Return p(s) for coeffs (..., D+1) (powers last) at points s (..., K) -> (..., K)."""
    value = coeffs[..., -1:] * np.ones_like(s)
    for m in range(coeffs.shape[-1] - 2, -1, -1):
        value = value * s + coeffs[..., m : m + 1]
    return value


def critical_points(coeffs: np.ndarray) -> np.ndarray:
    """Return candidate s in [0, 1], shape (..., K), containing every real root in [0, 1].

    ``coeffs`` (..., D+1), powers last; a vanishing leading coefficient is allowed.
    The end points 0 and 1 are always among the candidates.
    """
    degree = coeffs.shape[-1] - 1
    shape = coeffs.shape[:-1]
    parts = [np.zeros(shape + (1,)), np.ones(shape + (1,))]
    if degree == 1:
        parts.append(_safe_divide(-coeffs[..., :1], coeffs[..., 1:2]))
    elif degree == 2:
        parts.append(_quadratic_candidates(coeffs[..., 0], coeffs[..., 1], coeffs[..., 2]))
    elif degree >= 3:
        parts.append(_companion_candidates(coeffs))
    return np.clip(np.concatenate(parts, axis=-1), 0.0, 1.0)


def _safe_divide(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    # Dividing by inf where the denominator vanishes yields 0: an end point, a harmless candidate.
    return numerator / np.where(denominator != 0.0, denominator, np.inf)


def _quadratic_candidates(c0, c1, c2) -> np.ndarray:
    """Real roots of c2 s^2 + c1 s + c0 (stable form), the vertex, and the root if c2 = 0."""
    sqrt_disc = np.sqrt(np.maximum(c1 * c1 - 4.0 * c2 * c0, 0.0))
    q = -0.5 * (c1 + np.copysign(sqrt_disc, c1))
    return np.stack(
        [
            _safe_divide(q, c2),
            _safe_divide(c0, q),
            _safe_divide(-c1, 2.0 * c2),
            _safe_divide(-c0, c1),
        ],
        axis=-1,
    )


def _companion_candidates(coeffs: np.ndarray, newton_steps: int = 3) -> np.ndarray:
    """Real parts of all roots (companion matrix, Newton-polished) and the lower-degree roots."""
    degree = coeffs.shape[-1] - 1
    lead = coeffs[..., -1]
    scale = np.max(np.abs(coeffs), axis=-1)
    # A vanishing leading coefficient is replaced by a tiny one: the spurious root it
    # creates is huge (clipped away), the others stay and are polished below; the
    # roots of the truncated polynomial are added too, exact when the lead is 0.
    tiny = np.where(scale > 0.0, scale, 1.0) * 1e-14
    safe_lead = np.where(np.abs(lead) > tiny, lead, tiny)
    companion = np.zeros(coeffs.shape[:-1] + (degree, degree))
    companion[..., 1:, :-1] = np.eye(degree - 1)
    companion[..., :, -1] = -coeffs[..., :-1] / safe_lead[..., None]
    roots = np.clip(np.real(np.linalg.eigvals(companion)), -1.0, 2.0)
    slope = derivative(coeffs)
    for _ in range(newton_steps):
        step = _safe_divide(horner(coeffs, roots), horner(slope, roots))
        roots = np.clip(roots - step, -1.0, 2.0)
    return np.concatenate([roots, critical_points(coeffs[..., :-1])], axis=-1)


def polynomial_abs_max(coeffs: np.ndarray) -> np.ndarray:
    """Return max over s in [0, 1] of |p(s)|, coeffs (..., D+1) powers last -> (...)."""
    if coeffs.shape[-1] == 1:
        return np.abs(coeffs[..., 0])
    candidates = critical_points(derivative(coeffs))
    return np.max(np.abs(horner(coeffs, candidates)), axis=-1)


def exact_peaks(coefficients: np.ndarray, segment_times_s) -> SplinePeaks:
    """Return exact per-segment, per-joint maxima of |q'|, |q''|, |q'''| (rad/s^r).

    Parameters
    ----------
    coefficients : ndarray, shape (B, n, D + 1, J)
        Normalised coefficients from :func:`~delta_ocp.spline_system.solve_coefficients`.
    segment_times_s : array_like, shape (B, n)
    """
    times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))[:, :, None]
    powers_last = np.swapaxes(np.asarray(coefficients, dtype=float), -1, -2)  # (B, n, J, D+1)
    peaks = []
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        current = powers_last
        for order in ORDERS:
            current = derivative(current)
            peaks.append(polynomial_abs_max(current) / times**order)
    return SplinePeaks(*peaks)
