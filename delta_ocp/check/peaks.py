"""Exact peaks of |velocity|, |acceleration| and |jerk| of piecewise polynomials.

No sampling: on each segment the maximum of |p^(r)| over s in [0, 1] is taken
over the end points and the real roots, inside the segment, of p^(r+1). Roots
of degree <= 2 come in closed form, higher ones from companion-matrix
eigenvalues polished by Newton steps. Extra candidate points inside [0, 1]
(the vertex of a quadratic, the real part of a complex pair, a clipped root)
can only lower-bound the maximum, so adding them is always safe; what must
never happen is missing a real root in [0, 1], and every one is included.

:func:`exact_peaks` is written for a swarm of some twenty splines, where NumPy's
per-call overhead, not arithmetic, sets the cost: one matmul with a constant
matrix (cached per degree) gives every derivative's coefficients and end values
for all (B, n, J) polynomials at once, roots of degree <= 2 come from a few
whole-array operations with no per-call constants or concatenations, and every
array is contiguous with the polynomial index last.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..trajectory.polynomial import companion_candidates, derivative_matrix

__all__ = ["SplinePeaks", "exact_peaks"]

#: Derivative orders reported: 1 velocity, 2 acceleration, 3 jerk.
ORDERS = (1, 2, 3)

#: Polynomials per matrix product in :func:`exact_peaks` (small enough to stay single-threaded).
_BLOCK_COLUMNS = 4096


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


def exact_peaks(coefficients: np.ndarray, segment_times_s, orders=ORDERS) -> SplinePeaks:
    """Return exact per-segment, per-joint maxima of |q'|, |q''|, |q'''| (rad/s^r).

    Parameters
    ----------
    coefficients : ndarray, shape (B, n, D + 1, J)
        Normalised coefficients from :func:`~delta_ocp.spline_system.solve_coefficients`.
    segment_times_s : array_like, shape (B, n)
    orders : subset of (1, 2, 3)
        The derivatives to compute; the others are NaN. A swarm's loop needs only the
        limited ones, and their peaks are the same bit for bit.

    Returns
    -------
    SplinePeaks
        Arrays of shape (B, n, J).
    """
    coefficients = np.asarray(coefficients, dtype=float)
    batch, n, size, joints = coefficients.shape
    plan = _peak_plan(size - 1)
    times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))
    # (D + 1, B n J), powers first: every row below is one contiguous array of polynomials.
    flat = coefficients.transpose(2, 0, 1, 3).reshape(size, -1)
    rows = np.empty((plan.matrix.shape[0], flat.shape[1]))
    # In column blocks: one large product goes multi-threaded in BLAS, and on a busy
    # machine waiting for the second thread cost 10 ms for B = 2000 instead of 0.2 ms.
    for first in range(0, flat.shape[1], _BLOCK_COLUMNS):
        block = slice(first, first + _BLOCK_COLUMNS)
        np.matmul(plan.matrix, flat[:, block], out=rows[:, block])
    count = len(ORDERS)
    if tuple(orders) == ORDERS:  # all at once: fewer, larger operations
        ends = np.abs(rows[: 2 * count])
        peaks = np.maximum(ends[:count], ends[count:])  # (3, B n J)
    else:
        peaks = np.full((count, rows.shape[1]), np.nan)
        for index, order in enumerate(ORDERS):
            if order in orders:
                np.maximum(np.abs(rows[index]), np.abs(rows[count + index]), out=peaks[index])
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        for index, order in enumerate(ORDERS):
            interior = _interior_peak(plan, rows, order) if order in orders else None
            if interior is not None:
                np.maximum(peaks[index], interior, out=peaks[index])
    scale = times[None, :, :, None] ** plan.orders  # (3, B, n, 1): t^r
    peaks = peaks.reshape(count, batch, n, joints) / scale
    return SplinePeaks(peaks[0], peaks[1], peaks[2])


@dataclass(frozen=True)
class _PeakPlan:
    """Constant rows for one padded degree D: ``rows = matrix @ coefficients``.

    Rows 0..2 are p^(r)(0) and rows 3..5 p^(r)(1) for r = 1, 2, 3;
    ``value_rows[r]`` are the coefficients of p^(r) (lowest power first) and
    ``root_rows[r]`` those used to find the roots of p^(r+1): (-e0, e1) for a
    line, (-a0, a1 / 2, -a2) for a quadratic, the plain coefficients above.
    """

    degree: int
    matrix: np.ndarray
    value_rows: dict[int, slice]
    root_rows: dict[int, slice]
    orders: np.ndarray


@lru_cache(maxsize=16)
def _peak_plan(degree: int) -> _PeakPlan:
    count = len(ORDERS)
    ends = np.zeros((2 * count, degree + 1))
    for index, order in enumerate(ORDERS):
        rows = derivative_matrix(degree, order)
        if rows.size:  # else p^(r) = 0 and both end rows stay 0
            ends[index] = rows[0]  # p^(r)(0)
            ends[count + index] = rows.sum(axis=0)  # p^(r)(1)
    blocks, value_rows, root_rows = [ends], {}, {}
    start = 2 * count
    for order in ORDERS:
        root_degree = degree - order - 1  # degree of p^(r+1)
        if root_degree < 1:
            continue  # p^(r) is a line or a constant: its extremes are at the end points
        values = derivative_matrix(degree, order)
        slope = derivative_matrix(degree, order + 1)
        if root_degree == 1:
            slope = slope * np.array([[-1.0], [1.0]])
        elif root_degree == 2:
            slope = slope * np.array([[-1.0], [0.5], [-1.0]])
        value_rows[order] = slice(start, start + len(values))
        root_rows[order] = slice(start + len(values), start + len(values) + len(slope))
        blocks += [values, slope]
        start += len(values) + len(slope)
    matrix = np.concatenate(blocks)
    orders = np.array(ORDERS, dtype=float)[:, None, None, None]
    for array in (matrix, orders):
        array.setflags(write=False)
    return _PeakPlan(degree, matrix, value_rows, root_rows, orders)


def _interior_peak(plan: _PeakPlan, rows: np.ndarray, order: int) -> np.ndarray | None:
    """Return max |p^(r)| over the interior candidates, shape (M,), or None if there are none."""
    if order not in plan.root_rows:
        return None
    root = rows[plan.root_rows[order]]
    if len(root) == 2:  # p^(r+1) = e0 + e1 s: the root -e0 / e1
        candidates = (root[0] / root[1])[None]
    elif len(root) == 3:  # p^(r+1) = a0 + 2 b s + a2 s^2 (b = a1 / 2), roots in stable form
        minus_a0, half_b, minus_a2 = root
        # A negative discriminant (clipped to 0) leaves the vertex: a harmless candidate.
        sqrt_disc = np.sqrt(np.maximum(half_b * half_b - minus_a0 * minus_a2, 0.0))
        q = half_b + np.copysign(sqrt_disc, half_b)
        candidates = np.empty((2, root.shape[1]))
        # a2 = 0 sends the first to +-inf (clipped to an end point) and makes the second
        # the line's root -a0 / a1; 0 / 0 gives NaN, which fmax maps to the end point 0.
        np.divide(q, minus_a2, out=candidates[0])
        np.divide(minus_a0, q, out=candidates[1])
    else:
        candidates = np.ascontiguousarray(companion_candidates(root.T).T)
    np.fmax(candidates, 0.0, out=candidates)
    np.fmin(candidates, 1.0, out=candidates)
    values = _horner_rows(rows[plan.value_rows[order]], candidates)
    np.abs(values, out=values)
    return np.maximum(values[0], values[1]) if len(values) == 2 else np.max(values, axis=0)


def _horner_rows(coefficient_rows: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Return p(s) for coefficient rows (D + 1, M), lowest power first, at s (K, M) -> (K, M)."""
    value = coefficient_rows[-1] * s
    for coefficient in coefficient_rows[-2:0:-1]:
        value += coefficient
        value *= s
    value += coefficient_rows[0]
    return value
