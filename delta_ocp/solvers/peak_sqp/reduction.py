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

where A1_i, A2_i touch only the two continuity rows of knot i: two columns of the
inverse per knot (solved for with the coefficients), and the chain rule to t.
Gradients are computed only for the rows that enter a QP. Rows far from their limit
(``keep``) are left out of the linearisation, never out of ``max_violation`` when it
is positive.

Only polynomials that can come near a limit need their roots: a piece whose
Bernstein hull stays ``RANGE_KEEP`` inside the joint range gets its angle rows at
s = 0 only (a valid row, below that bound, so never kept and never the largest
violation), which spares the companion eigenvalues of most pieces.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache
from itertools import pairwise

import numpy as np

from ...check.joint_range import bernstein_matrix
from ...errors import DeltaOCPError
from ...problem import SegmentTimeProblem
from ...trajectory.polynomial import critical_points, derivative, falling_factorial, horner
from ...trajectory.spline_system import spline_structure

__all__ = ["DEFAULT_KEEP", "RANGE_KEEP", "Linearisation", "LinearisationBatch", "PeakModel"]

#: Rows at or below this value (half their limit, or half the range width inside the
#: range) are too far from active to enter the QP; a step reaching them is caught by
#: the exact merit of the line search and they enter at the next iterate.
DEFAULT_KEEP = -0.5

#: The joint range's rows enter only within this fraction of the range width of a
#: limit; a piece whose Bernstein hull stays that far inside gets no roots.
RANGE_KEEP = -0.1


@dataclass(frozen=True)
class _Layout:
    """What each row is, the same at every t: arrays (K,) over the rows of one vector."""

    order: np.ndarray  # 0 for the joint range
    segment: np.ndarray
    joint: np.ndarray
    side: np.ndarray  # +1 angle over the upper limit, -1 under the lower; +1 for rates
    group: np.ndarray  # first row of the row's polynomial
    group_size: np.ndarray
    keep: np.ndarray  # threshold above which the row enters the QP
    limit: np.ndarray  # the row's limit (rad/s^r), 1 for the range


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
        self.structure = structure = spline_structure(problem.degrees)
        self.rhs = structure.select @ problem.knots_rad  # (N, J)
        self.n_segments = problem.n_segments
        self.n_joints = int(problem.knots_rad.shape[1])
        self.orders = (0, *problem.limits.active_orders)
        self.limits = {r: np.asarray(problem.limits.by_order(r), float) for r in self.orders[1:]}
        self.joint_limits_rad = tuple(float(v) for v in problem.geometry.joint_limits_rad)
        self._gather = _padding_index(structure)
        self._bernstein = bernstein_matrix(structure.max_degree)
        degree = structure.max_degree
        # m! / (m - r)! for r = 0..3 and m = 0..D (0 where m < r): q^(r) from the a_m.
        self._falling = np.array(
            [[falling_factorial(m, r) for m in range(degree + 1)] for r in range(4)], float
        )
        self._knot_rows = _continuity_rows(structure.degrees)
        # [b | e_i for the two continuity rows of each knot]: A^-1 of these is all we need.
        units = np.zeros((structure.n_unknowns, self._knot_rows[0].size))
        units[self._knot_rows[0].ravel(), np.arange(units.shape[1])] = 1.0
        self._rhs_and_units = np.concatenate([self.rhs, units], axis=1)
        self.candidates = {r: _candidate_count(degree - r) for r in self.orders}
        self.layout = self._layout()

    def _layout(self) -> _Layout:
        n, joints = self.n_segments, self.n_joints
        names = ("order", "segment", "joint", "side", "keep", "group", "group_size")
        columns = {name: [] for name in names}
        offset = 0
        for order in self.orders:
            count = self.candidates[order]
            for side in (1, -1) if order == 0 else (1,):
                size = n * joints * count  # segment-major, then joint, then candidate
                columns["order"].append(np.full(size, order))
                columns["segment"].append(np.repeat(np.arange(n), joints * count))
                columns["joint"].append(np.tile(np.repeat(np.arange(joints), count), n))
                columns["side"].append(np.full(size, side))
                columns["keep"].append(np.full(size, RANGE_KEEP if order == 0 else self.keep))
                columns["group"].append(offset + count * (np.arange(size) // count))
                columns["group_size"].append(np.full(size, count))
                offset += size
        arrays = {name: np.concatenate(parts) for name, parts in columns.items()}
        limit = np.ones(arrays["order"].size)
        for order in self.orders[1:]:
            rows = arrays["order"] == order
            limit[rows] = self.limits[order][arrays["joint"][rows]]
        return _Layout(**arrays, limit=limit)

    def linearise(self, segment_times_s) -> Linearisation:
        """Return the rows at one time vector (n,); gradients are computed on request."""
        return self.linearise_batch(np.asarray(segment_times_s, dtype=float)[None]).point(0)

    def linearise_batch(self, segment_times_s) -> LinearisationBatch:
        """Return the rows at S time vectors (S, n) at once (the lockstep of the starts)."""
        times = np.asarray(segment_times_s, dtype=float)
        # One solve per vector gives its coefficients and the columns of A^-1 that their
        # n derivatives need (cheaper than the whole inverse at every size).
        right = np.broadcast_to(self._rhs_and_units, (len(times), *self._rhs_and_units.shape))
        solution = np.linalg.solve(self.structure.matrix(times), right)
        joints = self.n_joints
        return LinearisationBatch(self, times, solution[..., joints:], solution[..., :joints])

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


@lru_cache(maxsize=32)
def _continuity_rows(degrees: tuple[int, ...]):
    """(rows (n - 1, 2), A1 rows, A2 rows (n - 1, 2, N)): the rows knot i's ratio touches."""
    structure = spline_structure(degrees)
    count = structure.n_segments - 1
    rows = np.zeros((count, 2), dtype=int)
    for i in range(count):
        touched = np.flatnonzero(np.any(structure.a1[i] != 0, 1) | np.any(structure.a2[i] != 0, 1))
        if touched.size != 2:  # the C1 and C2 rows of the knot, nothing else
            raise AssertionError(f"knot {i} touches rows {touched.tolist()}, expected 2")
        rows[i] = touched
    index = np.arange(count)[:, None]
    arrays = (rows, structure.a1[index, rows], structure.a2[index, rows])
    for array in arrays:  # shared by every model of these degrees
        array.setflags(write=False)
    return arrays


@lru_cache(maxsize=16)
def _candidate_count(degree: int) -> int:
    """K: the candidates critical_points gives for a polynomial of this degree's derivative."""
    probe = np.ones((1, degree + 1))
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        return int(critical_points(derivative(probe)).shape[-1])


class LinearisationBatch:
    """The rows of S time vectors: values now, gradients of chosen rows on request.

    Attributes
    ----------
    times_s : ndarray (S, n)
    values : ndarray (S, K), every row (<= 0 feasible)
    signed : ndarray (S, K), q^(r)(s) at each row's candidate (normalised time)
    points : ndarray (S, K), each row's candidate s
    max_violation : ndarray (S,), max of ``values``: the checker's max_violation to
        rounding wherever it exceeds the keep thresholds (all of it that matters)
    kept : list of S index arrays, the rows that enter the QP
    """

    def __init__(self, model: PeakModel, times, knot_columns, flat) -> None:
        self.model = model
        self.times_s = times
        self._knot_columns = knot_columns  # (S, N, 2 (n - 1)): A^-1 e_i, knot rows i
        self._flat = flat  # (S, N, J)
        coefficients = model.padded(flat)  # (S, n, D + 1, J)
        by_poly = coefficients.transpose(0, 1, 3, 2)  # (S, n, J, D + 1), powers last
        points, signed = [], []
        for order in model.orders:
            block_points, block_values = _order_block(model, by_poly, order)
            copies = 2 if order == 0 else 1
            points += [block_points.reshape(len(times), -1)] * copies
            signed += [block_values.reshape(len(times), -1)] * copies
        self.points = np.concatenate(points, axis=1)
        self.signed = np.concatenate(signed, axis=1)
        self.values = self._row_values()
        self.max_violation = self.values.max(axis=1)
        self.kept = self._kept_rows()

    def _row_values(self) -> np.ndarray:
        layout = self.model.layout
        lower, upper = self.model.joint_limits_rad
        # Range rows: side * angle - (upper or -lower), over the width; rate rows:
        # |q^(r)(s)| / (t_k^r L) - 1.
        offset = np.where(layout.side > 0, upper, -lower)
        angle = (layout.side * self.signed - offset) / (upper - lower)
        scale = self.times_s[:, layout.segment] ** layout.order * layout.limit
        rate = np.abs(self.signed) / scale - 1.0
        return np.where(layout.order == 0, angle, rate)

    def _kept_rows(self) -> list[np.ndarray]:
        """Per vector, the rows above their keep threshold, less repeats: a row whose
        candidate repeats another of its polynomial (the same row twice, e.g. a root
        clipped onto an end point) enters the QP once. A repeat has its twin's value, so
        only the rows above the threshold need comparing."""
        layout = self.model.layout
        vector, row = np.nonzero(self.values > layout.keep)
        s, group = self.points[vector, row], layout.group[row]
        order = np.lexsort((s, group, vector))  # by vector, polynomial, then s
        vector, row, s, group = vector[order], row[order], s[order], group[order]
        repeat = np.zeros(row.size, dtype=bool)
        repeat[1:] = (vector[1:] == vector[:-1]) & (group[1:] == group[:-1])
        repeat[1:] &= np.diff(s) <= 1e-12
        vector, row = vector[~repeat], row[~repeat]
        bounds = np.searchsorted(vector, np.arange(len(self.times_s) + 1)).tolist()
        return [np.sort(row[a:b]) for a, b in pairwise(bounds)]

    def point(self, index: int) -> Linearisation:
        """The rows of time vector ``index`` alone."""
        return Linearisation(self, index)

    @cached_property
    def coefficient_derivatives(self) -> np.ndarray:
        """da / dt, shape (S, n_t, n, D + 1, J), from the columns of A^-1 at hand."""
        times = self.times_s
        batch, n = times.shape
        size, joints = self._flat.shape[1:]
        if n == 1:
            return np.zeros((batch, 1, n, self.model.structure.max_degree + 1, joints))
        _, first, second = self.model._knot_rows
        rho = times[:, :-1] / times[:, 1:]  # (S, n - 1)
        # (A1_i + 2 rho_i A2_i) a on knot i's two rows: (S, n - 1, 2, J)
        touched = (first + 2.0 * rho[:, :, None, None] * second) @ self._flat[:, None]
        columns = self._knot_columns.reshape(batch, size, n - 1, 2)  # A^-1's columns there
        # (S, n - 1, N, 2) @ (S, n - 1, 2, J): a batched matmul, 36x cheaper than the
        # same contraction by einsum at 16 segments.
        da_drho = -np.matmul(columns.transpose(0, 2, 1, 3), touched)  # (S, n - 1, N, J)
        # rho_i = t_i / t_{i+1}: d rho_i / d t_i = 1 / t_{i+1}, d / d t_{i+1} = -rho_i / t_{i+1}
        da_dt = np.zeros((batch, n, size, joints))
        da_dt[:, :-1] += da_drho / times[:, 1:, None, None]
        da_dt[:, 1:] -= da_drho * (rho / times[:, 1:])[:, :, None, None]
        return self.model.padded(da_dt)

    @cached_property
    def kept_gradients(self) -> list[np.ndarray]:
        """Per vector, (len(kept), n): the kept rows' gradients, all S vectors in one call
        (a few rejected line-search trials are computed needlessly; the calls saved on
        arrays of a few dozen rows are worth more)."""
        sizes = [rows.size for rows in self.kept]
        vectors = np.repeat(np.arange(len(self.kept)), sizes)
        gradients = self.gradients_at(vectors, np.concatenate(self.kept))
        bounds = np.cumsum([0, *sizes]).tolist()  # slices: np.split costs more than the rest
        return [gradients[a:b] for a, b in pairwise(bounds)]

    def gradients_of(self, index: int, rows: np.ndarray) -> np.ndarray:
        """d row / d t of the given rows of vector ``index``, (len(rows), n)."""
        return self.gradients_at(np.full(rows.size, index), rows)

    def gradients_at(self, vectors: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """d row / d t, (P, n), of row ``rows[p]`` of vector ``vectors[p]``, candidates held
        fixed (the envelope theorem)."""
        model, layout = self.model, self.model.layout
        n = self.times_s.shape[1]
        if rows.size == 0:
            return np.zeros((0, n))
        order, segment, joint = layout.order[rows], layout.segment[rows], layout.joint[rows]
        degree = model.structure.max_degree
        powers = np.arange(degree + 1)
        s = self.points[vectors, rows]
        # q^(r)(s) = sum_m m! / (m - r)! s^(m - r) a_m: the weight of each a_m per row.
        shifted = np.maximum(powers[None, :] - order[:, None], 0)
        weights = model._falling[order] * s[:, None] ** shifted
        # (P, n_t, D + 1): the index arrays, split by slices, come first.
        da_dt = self.coefficient_derivatives[vectors, :, segment, :, joint]
        slope = np.einsum("rm,rtm->rt", weights, da_dt)
        # Range rows: +-slope / width. Rate rows: sign(q^(r)) slope / (t_k^r L) minus the
        # derivative of the 1 / t_k^r factor of the row's own segment (zero for r = 0).
        lower, upper = model.joint_limits_rad
        angle = order == 0
        own = self.times_s[vectors, segment]
        scale = np.where(angle, upper - lower, own**order * layout.limit[rows])
        sign = np.where(angle, layout.side[rows], np.sign(self.signed[vectors, rows]))
        gradient = (sign / scale)[:, None] * slope
        ratio = self.values[vectors, rows] + 1.0
        gradient[np.arange(rows.size), segment] -= order * ratio / own
        return gradient


class Linearisation:
    """The rows of one time vector of a batch (a view).

    Attributes
    ----------
    times_s : ndarray (n,)
    values, points : ndarray (K,), every row and its candidate s
    kept : ndarray of int, the rows that enter the QP
    max_violation : float
    """

    def __init__(self, batch: LinearisationBatch, index: int) -> None:
        self._batch = batch
        self._index = index
        self.times_s = batch.times_s[index]
        self.values = batch.values[index]
        self.points = batch.points[index]
        self.kept = batch.kept[index]
        self.max_violation = float(batch.max_violation[index])

    @property
    def kept_gradients(self) -> np.ndarray:
        """(len(kept), n): the gradients of the kept rows."""
        return self._batch.kept_gradients[self._index]

    def gradients_of(self, rows: np.ndarray) -> np.ndarray:
        """(len(rows), n): the gradients of any rows, the kept ones from ``kept_gradients``."""
        rows = np.asarray(rows, dtype=int)
        where = np.minimum(np.searchsorted(self.kept, rows), max(self.kept.size - 1, 0))
        if self.kept.size and np.array_equal(self.kept[where], rows):
            return self.kept_gradients[where]
        return self._batch.gradients_of(self._index, rows)

    def block_rows(self, order: int) -> np.ndarray:
        """The indices of derivative ``order``'s rows (0: the joint range, both sides)."""
        return np.flatnonzero(self._batch.model.layout.order == order)

    def block_shape(self, order: int) -> tuple[int, int, int]:
        """(n, J, K) of derivative ``order``'s rows (one side for the range)."""
        model = self._batch.model
        return (model.n_segments, model.n_joints, model.candidates[order])

    def same_peak(self, rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Return, for each row of another time vector's linearisation, this one's row of
        the same polynomial whose candidate lies nearest to that row's s.

        Rows are laid out alike at every t (per block: segment, joint, candidate), so a
        row's polynomial is its run of K candidates; matching by s follows one local
        extreme as t moves, even when the root finder lists the roots in another order.
        """
        if rows.size == 0:
            return rows
        layout = self._batch.model.layout
        first, size = layout.group[rows], layout.group_size[rows]
        offsets = np.arange(int(size.max()))[None, :]
        candidates = np.minimum(first[:, None] + offsets, first[:, None] + size[:, None] - 1)
        nearest = np.argmin(np.abs(self.points[candidates] - points[:, None]), axis=1)
        return candidates[np.arange(rows.size), nearest]


def _order_block(model: PeakModel, by_poly: np.ndarray, order: int):
    """(points, signed values) of q^(order), each (S, n, J, K), for every polynomial.

    For the joint range (order 0) only the pieces whose Bernstein hull comes within
    ``RANGE_KEEP`` of a limit get their roots; the others keep s = 0 throughout.
    """
    values_poly = by_poly[..., order:] * model._falling[order, order:]  # q^(r), powers last
    slope = derivative(values_poly)
    count = model.candidates[order]
    if order == 0:
        hull = by_poly @ model._bernstein.T
        lower, upper = model.joint_limits_rad
        excess = np.maximum(lower - hull.min(axis=-1), hull.max(axis=-1) - upper)
        near = excess / (upper - lower) > RANGE_KEEP  # (S, n, J)
        points = np.zeros((*by_poly.shape[:3], count))
        if np.any(near):
            with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
                points[near] = critical_points(slope[near])
    else:
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            points = critical_points(slope)  # (S, n, J, K)
    return points, horner(values_poly, points)
