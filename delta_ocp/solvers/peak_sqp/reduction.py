"""The segment-time problem near one time vector: every exact peak as a smooth row.

Local reduction, as in semi-infinite programming: at a time vector t the limit
"max over s in [0, 1] of |q_kj^(r)(s)| / t_k^r <= L_j" of segment k, joint j and
derivative r holds if and only if it holds at the candidates of the exact checker
(the end points and the real roots of q^(r+1) in [0, 1]). Each candidate is one
row g(t) = |q^(r)(s)| / (t_k^r L_j) - 1 <= 0, and the joint range gives two rows
per candidate of q' (angle over the upper limit, under the lower one, over the
range width), so the largest row is the checker's max_violation.

The gradient of a row in t holds the candidate s fixed: at an interior extreme
d q^(r) / ds = 0, so by the envelope theorem the moving s adds nothing to first
order, and an end point does not move. What remains is the derivative of the
normalised coefficients a(t) of the spline, from its linear system
A(rho) a = b with rho_i = t_i / t_{i+1} (:mod:`delta_ocp.trajectory.spline_system`):

    da / drho_i = -A^-1 (A1_i + 2 rho_i A2_i) a,

one more solve with the LU factors already at hand, and the chain rule to t.
Rows far from their limit (``keep``) are left out of the linearisation, never out
of ``max_violation``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ...check.joint_range import bernstein_matrix
from ...errors import DeltaOCPError
from ...problem import SegmentTimeProblem
from ...trajectory.polynomial import critical_points, derivative, falling_factorial
from ...trajectory.spline_system import spline_structure

__all__ = ["DEFAULT_KEEP", "RANGE_KEEP", "Linearisation", "LinearisationBatch", "PeakModel"]

#: Rows at or below this value (half their limit, or half the range width inside the
#: range) are too far from active to enter the QP; a step reaching them is caught by
#: the exact merit of the line search and they enter at the next iterate.
DEFAULT_KEEP = -0.5

#: The joint range's rows enter only within this fraction of the range width of a
#: limit. While every piece's Bernstein hull stays that far inside (the usual case),
#: the range rows are the hull's bound, which no angle can exceed, and their roots are
#: not computed: the exact rows only matter near a limit.
RANGE_KEEP = -0.1


@dataclass(frozen=True)
class _OrderBlock:
    """One derivative order's rows, shaped (S, n, J, K): batch, segment, joint, candidate."""

    order: int
    points: np.ndarray  # s of each candidate
    values: np.ndarray  # signed q^(r)(s) (normalised time)
    powers: np.ndarray  # (n, J, K, D + 1 - r): s^m, for the gradient


class PeakModel:
    """Exact peak rows and their gradients for one square segment-time problem.

    Raises DeltaOCPError for a family with free coefficients: its peaks depend on
    more than the times (``ipopt_free`` solves those).
    """

    def __init__(self, problem: SegmentTimeProblem, keep: float = DEFAULT_KEEP) -> None:
        if problem.family.n_free:
            raise DeltaOCPError(
                f"the peak SQP needs a square family (no free coefficients), got degrees "
                f"{'-'.join(map(str, problem.degrees))}; use ipopt_free"
            )
        self.problem = problem
        self.keep = float(keep)
        self.structure = spline_structure(problem.degrees)
        self.rhs = self.structure.select @ problem.knots_rad  # (N, J)
        self.n_segments = problem.n_segments
        self.orders = problem.limits.active_orders
        self.limits = {r: np.asarray(problem.limits.by_order(r), float) for r in self.orders}
        self.joint_limits_rad = tuple(float(v) for v in problem.geometry.joint_limits_rad)
        self._gather = _padding_index(self.structure)
        self._bernstein = bernstein_matrix(self.structure.max_degree)
        self._row_groups = None
        degree = self.structure.max_degree
        self._falling = {
            r: np.array([falling_factorial(m, r) for m in range(r, degree + 1)], float)
            for r in (0, *self.orders)
        }

    def linearise(self, segment_times_s) -> Linearisation:
        """Return the rows at one time vector (n,); gradients are computed on request."""
        return self.linearise_batch(np.asarray(segment_times_s, dtype=float)[None]).point(0)

    def linearise_batch(self, segment_times_s) -> LinearisationBatch:
        """Return the rows at S time vectors (S, n) at once (the lockstep of the starts)."""
        times = np.asarray(segment_times_s, dtype=float)
        # One inverse per vector serves its coefficients and their n derivatives.
        inverse = np.linalg.inv(self.structure.matrix(times))
        return LinearisationBatch(self, times, inverse, inverse @ self.rhs)

    @property
    def row_groups(self) -> tuple[np.ndarray, np.ndarray]:
        """(first row, number of rows) of each row's polynomial, each (K,); set on first use."""
        return self._row_groups

    def _set_row_groups(self, blocks) -> None:
        starts, sizes, offset = [], [], 0
        for block in (blocks[0], *blocks):  # the angle block gives two sets of rows
            polys, size = block.points.shape[1] * block.points.shape[2], block.points.shape[3]
            first = offset + size * np.arange(polys)
            starts.append(np.repeat(first, size))
            sizes.append(np.full(polys * size, size))
            offset += polys * size
        self._row_groups = (np.concatenate(starts), np.concatenate(sizes))

    @cached_property
    def range_candidates(self) -> int:
        """K of the angle rows: the candidates critical_points gives for q' (fixed by D)."""
        degree = self.structure.max_degree
        probe = np.ones((1, degree + 1))
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            return int(critical_points(derivative(probe)).shape[-1])

    def padded(self, flat: np.ndarray) -> np.ndarray:
        """(..., N, J) stacked coefficients -> (..., n, D + 1, J), zero-padded."""
        extended = np.concatenate([flat, np.zeros((*flat.shape[:-2], 1, flat.shape[-1]))], -2)
        return extended[..., self._gather, :]


def _padding_index(structure) -> np.ndarray:
    """Index (n, D + 1) into the stacked coefficients, N (a zero row) past a degree."""
    index = np.full((structure.n_segments, structure.max_degree + 1), structure.n_unknowns)
    for k, degree in enumerate(structure.degrees):
        index[k, : degree + 1] = np.arange(structure.offsets[k], structure.offsets[k + 1])
    return index


class LinearisationBatch:
    """The rows of S time vectors: values now, gradients on first use.

    Attributes
    ----------
    times_s : ndarray (S, n)
    values : ndarray (S, K), every candidate's row (<= 0 feasible)
    max_violation : ndarray (S,), max of ``values`` (the checker's max_violation, to rounding)
    kept : list of S index arrays, the rows above ``keep`` (``RANGE_KEEP`` for the range)
    points : ndarray (S, K), each row's candidate s
    """

    def __init__(self, model: PeakModel, times, inverse, flat) -> None:
        self.model = model
        self.times_s = times
        self._inverse = inverse
        self._flat = flat  # (S, N, J)
        self.coefficients = model.padded(flat)  # (S, n, D + 1, J)
        # Polynomials per (segment, joint), powers last, for the root finders.
        by_poly = self.coefficients.transpose(0, 1, 3, 2)  # (S, n, J, D + 1)
        hull = by_poly @ model._bernstein.T  # Bernstein coefficients
        lower, upper = model.joint_limits_rad
        excess = np.maximum(lower - hull.min(axis=(1, 2, 3)), hull.max(axis=(1, 2, 3)) - upper)
        excess /= upper - lower
        # The angle rows are exact for the whole batch as soon as one hull comes near.
        self._range_bound = excess if np.all(excess <= RANGE_KEEP) else None
        orders = (0, *model.orders) if self._range_bound is None else model.orders
        blocks = [_order_block(by_poly, r, model._falling[r]) for r in orders]
        if self._range_bound is not None:  # the hull bounds every angle row: no roots
            blocks.insert(0, _screened_block(by_poly, model.range_candidates))
        self._blocks = blocks
        if model._row_groups is None:
            model._set_row_groups(blocks)
        self.values = self._row_values()
        self.max_violation = self.values.max(axis=1)
        n_range = 2 * self._block_size(0)
        keep = np.full(self.values.shape[1], model.keep)
        keep[:n_range] = RANGE_KEEP
        above = (self.values > keep) & ~self._repeated()
        self.kept = [np.flatnonzero(row) for row in above]

    def _repeated(self) -> np.ndarray:
        """(S, K): rows whose candidate repeats an earlier one of its polynomial (the same
        row twice, e.g. a root clipped onto an end point): one copy is enough for the QP."""
        batch = self.times_s.shape[0]
        parts = []
        for index, block in enumerate(self._blocks):
            points = block.points
            same = np.abs(points[..., :, None] - points[..., None, :]) <= 1e-12
            earlier = np.tril(np.ones(same.shape[-2:], dtype=bool), k=-1)
            repeated = np.any(same & earlier, axis=-1).reshape(batch, -1)
            parts += [repeated, repeated] if index == 0 else [repeated]
        return np.concatenate(parts, axis=1)

    def _block_size(self, index: int) -> int:
        return int(np.prod(self._blocks[index].points.shape[1:]))

    def point(self, index: int) -> Linearisation:
        """The rows of time vector ``index`` alone."""
        return Linearisation(self, index)

    def _row_values(self) -> np.ndarray:
        model, times = self.model, self.times_s
        batch = times.shape[0]
        lower, upper = model.joint_limits_rad
        width = upper - lower
        if self._range_bound is None:
            angle = self._blocks[0].values.reshape(batch, -1)
            parts = [(angle - upper) / width, (lower - angle) / width]
        else:
            bound = self._range_bound[:, None]
            parts = [np.broadcast_to(bound, (batch, 2 * self._block_size(0)))]
        for block in self._blocks[1:]:
            scale = times[:, :, None, None] ** block.order * model.limits[block.order][:, None]
            parts.append((np.abs(block.values) / scale).reshape(batch, -1) - 1.0)
        return np.concatenate(parts, axis=1)

    @cached_property
    def points(self) -> np.ndarray:
        batch = self.times_s.shape[0]
        angle = self._blocks[0].points.reshape(batch, -1)
        others = [b.points.reshape(batch, -1) for b in self._blocks[1:]]
        return np.concatenate([angle, angle, *others], axis=1)

    @cached_property
    def gradients(self) -> np.ndarray:
        """d row / d t of every row, shape (S, K, n) (candidates held fixed: the envelope)."""
        model, times = self.model, self.times_s
        batch, n = times.shape
        da_dt = self._coefficient_derivatives()  # (S, n_t, n, D + 1, J)
        lower, upper = model.joint_limits_rad
        width = upper - lower
        parts = []
        for block in self._blocks:
            r = block.order
            if r == 0 and self._range_bound is not None:  # never kept: no gradient needed
                parts.append(np.zeros((batch, 2 * self._block_size(0), n)))
                continue
            # d q^(r)(s) / dt = sum_m s^m (m + r)! / m! da_{m + r} / dt, per (k, j, candidate)
            scaled = da_dt[:, :, :, r:, :] * model._falling[r][:, None]
            slope = np.einsum("bnjkm,btnmj->bnjkt", block.powers, scaled)  # (S, n, J, K, n_t)
            if r == 0:
                slope = slope.reshape(batch, -1, n) / width
                parts += [slope, -slope]
                continue
            scale = times[:, :, None, None] ** r * model.limits[r][:, None]  # (S, n, J, 1)
            gradient = (np.sign(block.values) / scale)[..., None] * slope
            # The 1 / t_k^r factor of segment k's own rows.
            ratio = np.abs(block.values) / scale  # (S, n, J, K)
            own = np.arange(n)
            gradient[:, own, :, :, own] -= (
                r * ratio.transpose(1, 0, 2, 3) / times.T[:, :, None, None]
            )
            parts.append(gradient.reshape(batch, -1, n))
        return np.concatenate(parts, axis=1)

    def _coefficient_derivatives(self) -> np.ndarray:
        """da / dt, shape (S, n_t, n, D + 1, J), from the inverses of A already at hand."""
        structure, times = self.model.structure, self.times_s
        batch, n = times.shape
        if n == 1:
            return np.zeros((batch, 1, *self.coefficients.shape[1:]))
        rho = times[:, :-1] / times[:, 1:]  # (S, n - 1)
        # (S, n - 1, N, N): dA / drho_i = A1_i + 2 rho_i A2_i
        slope_matrix = structure.a1 + 2.0 * rho[:, :, None, None] * structure.a2
        rhs = -(slope_matrix @ self._flat[:, None])  # (S, n - 1, N, J)
        da_drho = self._inverse[:, None] @ rhs
        size, joints = self._flat.shape[1:]
        # rho_i = t_i / t_{i+1}: d rho_i / d t_i = 1 / t_{i+1}, d / d t_{i+1} = -rho_i / t_{i+1}
        da_dt = np.zeros((batch, n, size, joints))
        da_dt[:, :-1] += da_drho / times[:, 1:, None, None]
        da_dt[:, 1:] -= da_drho * (rho / times[:, 1:])[:, :, None, None]
        return self.model.padded(da_dt)


class Linearisation:
    """The rows of one time vector of a batch (a view).

    Attributes
    ----------
    times_s : ndarray (n,)
    values : ndarray (K,), every candidate's row (<= 0 feasible)
    kept : ndarray of int, the rows above ``keep``
    max_violation : float
    points, gradients : ndarray (K,), (K, n)
    """

    def __init__(self, batch: LinearisationBatch, index: int) -> None:
        self._batch = batch
        self._index = index
        self.times_s = batch.times_s[index]
        self.values = batch.values[index]
        self.kept = batch.kept[index]
        self.max_violation = float(batch.max_violation[index])

    @property
    def points(self) -> np.ndarray:
        return self._batch.points[self._index]

    @property
    def gradients(self) -> np.ndarray:
        return self._batch.gradients[self._index]

    @property
    def range_screened(self) -> bool:
        """True when the angle rows are the Bernstein hull's bound (no limit near)."""
        return self._batch._range_bound is not None

    def block_rows(self, order: int) -> slice:
        """The rows of derivative ``order`` (0: the joint range, both sides), as a slice."""
        sizes = [2 * self._batch._block_size(0)] + [
            self._batch._block_size(i) for i in range(1, len(self._batch._blocks))
        ]
        orders = [b.order for b in self._batch._blocks]
        first = sum(sizes[: orders.index(order)])
        return slice(first, first + sizes[orders.index(order)])

    def block_shape(self, order: int) -> tuple[int, ...]:
        """(n, J, K) of derivative ``order``'s rows (one side for the range)."""
        orders = [b.order for b in self._batch._blocks]
        return self._batch._blocks[orders.index(order)].points.shape[1:]

    def same_peak(self, rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Return, for each row of another time vector's linearisation, this one's row of
        the same polynomial whose candidate lies nearest to that row's s.

        Rows are laid out alike at every t (per block: segment, joint, candidate), so a
        row's polynomial is its run of K candidates; matching by s follows one local
        extreme as t moves, even when the root finder lists the roots in another order.
        """
        if rows.size == 0:
            return rows
        starts, sizes = self._batch.model.row_groups
        first, size = starts[rows], sizes[rows]
        offsets = np.arange(int(size.max()))[None, :]
        candidates = np.minimum(first[:, None] + offsets, first[:, None] + size[:, None] - 1)
        nearest = np.argmin(np.abs(self.points[candidates] - points[:, None]), axis=1)
        return candidates[np.arange(rows.size), nearest]


def _order_block(by_poly: np.ndarray, order: int, falling: np.ndarray) -> _OrderBlock:
    """Candidates and signed values of q^(order) for every (segment, joint) polynomial."""
    values_poly = by_poly[..., order:] * falling  # q^(r), powers last
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        points = critical_points(derivative(values_poly))  # (S, n, J, K)
    powers = points[..., None] ** np.arange(values_poly.shape[-1])  # (S, n, J, K, D + 1 - r)
    values = np.einsum("bnjkm,bnjm->bnjk", powers, values_poly)
    return _OrderBlock(order, points, values, powers)


def _screened_block(by_poly: np.ndarray, candidates: int) -> _OrderBlock:
    """The angle block's layout without its roots (every row is the hull's bound)."""
    shape = (*by_poly.shape[:3], candidates)
    return _OrderBlock(0, np.zeros(shape), np.zeros(shape), np.zeros((*shape, by_poly.shape[-1])))
