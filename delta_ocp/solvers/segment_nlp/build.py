"""The segment-time NLP in CasADi, built once per (degrees, active limits, joints) and cached.

Decision variables are the segment times t (n) and the stacked normalised
coefficients C (N x J). The spline conditions are
:func:`~delta_ocp.trajectory.spline_system.symbolic_condition_residual` (the one
symbolic construction, shared with ``build_coefficient_function``), polynomial
in (t, C).

A limit L on derivative r of segment k at a point s in [0, 1] is one two-sided row

    -L <= p_k^(r)(s) / t_k^r <= L,

and the joint range [lower, upper] is the same kind of row with r = 0 (order 0
below): lower <= p_k(s) <= upper.

The points are a fixed uniform grid per segment plus *slots*, NLP parameters,
one per complex root of p_k^(r+1) (deg_k - r - 1 of them per segment, joint and
order): the solve loop fills them with the real parts of those roots, so every
interior extremum of p_k^(r) of the current iterate is constrained. Any s in
[0, 1] gives a valid (necessary) constraint, so a slot can never cut off a
feasible point: the NLP is a relaxation of the continuous problem, and
certification is left to the exact checker.
Knots and slots are parameters and the limits are row bounds, so one built
solver serves every problem of the same shape; a layer of slots not yet in use
gets infinite row bounds, so one build also serves every round of the exchange.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from ..._logging import get_logger
from ...trajectory.polynomial import (
    companion_roots,
    derivative,
    derivative_row,
    falling_factorial,
)
from ...trajectory.spline_system import spline_structure, symbolic_condition_residual

__all__ = [
    "ANGLE_ORDER",
    "DEFAULT_GRID_INTERVALS",
    "DEFAULT_SLOT_LAYERS",
    "IPOPT_OPTIONS",
    "RANGE_END_OPTIONS",
    "WARM_START_OPTIONS",
    "SegmentTimeNLP",
    "build_segment_time_nlp",
    "cached_segment_time_nlp",
    "cold_and_warm_solvers",
    "critical_slots",
    "knots_at_range_end",
]

logger = get_logger(__name__)

#: Uniform grid s = i / DEFAULT_GRID_INTERVALS per segment (0, 1 and 6 interior points).
DEFAULT_GRID_INTERVALS = 7

#: Rounds of critical points kept as constraints (also the default round cap). One layer
#: alone can cycle: a peak whose slot moves to the other local maximum is released and
#: comes back next round. Keeping every round's points makes the exchange a cutting-plane
#: method (the constraint set only grows). With a segment time on its bound the violation
#: only falls about 4x per round (the frozen slots miss the curvature of the peak in s),
#: so reaching the 1e-9 certificate from 1e-2 takes about 13 rounds: 30 leaves margin.
DEFAULT_SLOT_LAYERS = 30

#: Order 0 of the rows: the joint angle itself, bounded by the joint range.
ANGLE_ORDER = 0

#: Every IPOPT / nlpsol option used, in one place. Silent; tight tolerances because the
#: result is certified by the exact checker and any residual excess costs (lambda - 1) T.
IPOPT_OPTIONS: dict = {
    "expand": True,
    "print_time": False,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-12,
    "ipopt.acceptable_tol": 1e-9,
    "ipopt.constr_viol_tol": 1e-12,
    "ipopt.max_iter": 300,
    "ipopt.mu_strategy": "adaptive",
    "ipopt.bound_relax_factor": 0.0,
}

#: Added for the re-solves of the exchange loop, started from the previous primal-dual point.
#: The pushes keep the warm point 1e-5 inside its bounds: at 1e-9 the new layer's rows,
#: violated at the warm point, sent IPOPT into its restoration phase from slacks and
#: multipliers pinned to their bounds (a 16-segment round took 56 iterations); 1e-5 cut
#: the iterations of the default policy by 23 % at 8 and 46 % at 16 segments and left
#: them within 8 % at 4 (three seeded tasks per length and the paper cases).
WARM_START_OPTIONS: dict = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-5,
    "ipopt.warm_start_slack_bound_push": 1e-5,
    "ipopt.warm_start_mult_bound_push": 1e-5,
    "ipopt.mu_init": 1e-9,
}


#: Added for a task with a key point on a joint-range end (:func:`knots_at_range_end`).
#: There the feasible set can have no interior: an interior key point on the range's end
#: forces that joint to stop there (arriving at the bound from below with any speed
#: overshoots it on the other side), and a segment between two such key points can be
#: held on the bound, so its angle rows are met with equality by every feasible point.
#: With the rows' bounds exact (``bound_relax_factor`` 0), IPOPT's slacks have no room:
#: on varied task 31122 every start stalled (iteration cap, failed restoration) and the
#: best certified 0.33 % above the optimum. Relaxed by 1e-10 of each bound, the scaled
#: start reaches the optimum; any excess is the certificate's to judge. Tasks without
#: such a key point keep the exact bounds (their NLPs, and answers, are unchanged).
RANGE_END_OPTIONS: dict = {"ipopt.bound_relax_factor": 1e-10}


#: The derivative functions an IPOPT nlpsol generates, by the option that accepts them.
_DERIVATIVE_OPTIONS = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l"}


def cold_and_warm_solvers(name: str, nlp: dict, extra_options: dict | None = None):
    """Return IPOPT nlpsols (cold, warm) for one NLP, the warm one reusing the derivatives.

    Generating the gradient, the constraint Jacobian and the Hessian of the Lagrangian is
    most of an nlpsol's construction; the warm solver differs only in IPOPT options, so
    it is handed the cold solver's functions instead of deriving them again (the same
    functions, so the same numbers; its construction is about 3x cheaper).
    ``extra_options`` go to both (e.g. :data:`RANGE_END_OPTIONS`).
    """
    extra = dict(extra_options or {})
    cold = ca.nlpsol(name, "ipopt", nlp, {**IPOPT_OPTIONS, **extra})
    derivatives = {  # no Hessian with IPOPT's limited-memory approximation
        key: cold.get_function(fn)
        for key, fn in _DERIVATIVE_OPTIONS.items()
        if cold.has_function(fn)
    }
    warm = ca.nlpsol(
        f"{name}_warm",
        "ipopt",
        nlp,
        {**IPOPT_OPTIONS, **extra, **WARM_START_OPTIONS, **derivatives},
    )
    return cold, warm


@dataclass(frozen=True)
class SegmentTimeNLP:
    """A built IPOPT solver for one problem shape and how to pack its vectors.

    Attributes
    ----------
    degrees : tuple of int (n,)
    active_orders : tuple of int, the limited derivative orders (subset of 1, 2, 3)
    n_joints : int, J
    grid : ndarray (G + 1,), the fixed points s in [0, 1] of every segment
    solver : casadi.Function, ``nlpsol('segment_time_nlp', 'ipopt', ...)`` (cold starts)
    warm_solver : casadi.Function, the same NLP with IPOPT's warm-start options
    row_order, row_joint, row_layer : ndarray of int (m - N J,), derivative order
        (0 = joint angle), joint and slot layer (-1 for a fixed grid row) of each row
        after the N J equalities
    n_equalities : int, N * J
    slot_counts : tuple of (segment, order, count), in parameter order; each count is
        repeated for every joint (joint-major inside a (segment, order) block)
    n_slot_layers : int, copies of the slots: layer i holds the critical points of
        exchange round i (the whole set stays constrained, so the exchange cannot
        cycle); their rows are the last ones, one block per layer
    build_time_s : float, wall time of building the solver
    options : dict, the nlpsol options used
    slot_correction : bool, slot rows follow the peak (:func:`_corrected_point`)
    """

    degrees: tuple[int, ...]
    active_orders: tuple[int, ...]
    n_joints: int
    grid: np.ndarray
    solver: ca.Function
    warm_solver: ca.Function
    row_order: np.ndarray
    row_joint: np.ndarray
    row_layer: np.ndarray
    n_equalities: int
    slot_counts: tuple[tuple[int, int, int], ...]
    n_slot_layers: int
    build_time_s: float
    options: dict = field(default_factory=dict)
    slot_correction: bool = True

    @property
    def n_segments(self) -> int:
        """Number of segments n."""
        return len(self.degrees)

    @property
    def n_slots(self) -> int:
        """Number of slot parameters (critical-point abscissae) in one layer.

        Each slot constrains one row, so this is also the row count of one layer's block.
        """
        return sum(count for _, _, count in self.slot_counts) * self.n_joints

    @property
    def n_constraints(self) -> int:
        """Number of constraint rows m."""
        return self.n_equalities + int(self.row_order.size)

    @property
    def n_fixed_rows(self) -> int:
        """Rows before the slot layers: the equalities and the grid rows."""
        return self.n_constraints - self.n_slot_layers * self.n_slots

    def pack_x(self, segment_times_s: np.ndarray, stacked_coefficients: np.ndarray) -> np.ndarray:
        """Return the decision vector from t (n,) and stacked coefficients C (N, J)."""
        return np.concatenate([segment_times_s, np.ravel(stacked_coefficients, order="F")])

    def unpack_times(self, x: np.ndarray) -> np.ndarray:
        """Return the segment times (n,) from a decision vector."""
        return np.asarray(x, dtype=float).ravel()[: self.n_segments]

    def pack_parameters(self, knots_rad: np.ndarray, slot_layers) -> np.ndarray:
        """Return the parameter vector from knots (n + 1, J) and up to n_slot_layers slot vectors.

        ``slot_layers`` (each (n_slots,)) fill the first layers; the unused ones get a
        neutral point, their rows being unbounded (see :meth:`constraint_bounds`).
        """
        if not 1 <= len(slot_layers) <= self.n_slot_layers:
            raise ValueError(
                f"1..{self.n_slot_layers} slot layers expected, got {len(slot_layers)}"
            )
        unused = [np.full(self.n_slots, 0.5)] * (self.n_slot_layers - len(slot_layers))
        return np.concatenate(
            [np.ravel(knots_rad, order="F"), *map(np.ravel, slot_layers), *unused]
        )

    def constraint_bounds(
        self, limits, joint_limits_rad, n_layers: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return (lbg, ubg), shape (m,): the limits, the joint range, the used layers only.

        ``limits`` is a KinematicLimits (or anything with ``by_order``); rows of slot
        layers >= ``n_layers`` get infinite bounds, i.e. are not constraints at all.
        """
        low = np.zeros((4, self.n_joints))
        high = np.zeros((4, self.n_joints))
        low[ANGLE_ORDER], high[ANGLE_ORDER] = (float(v) for v in joint_limits_rad)
        for order in self.active_orders:
            bound = np.asarray(limits.by_order(order), dtype=float)
            low[order], high[order] = -bound, bound
        lower = low[self.row_order, self.row_joint]
        upper = high[self.row_order, self.row_joint]
        unused = self.row_layer >= n_layers
        lower[unused], upper[unused] = -np.inf, np.inf
        zeros = np.zeros(self.n_equalities)
        return np.concatenate([zeros, lower]), np.concatenate([zeros, upper])

    def slot_values(self, coefficients: np.ndarray, knots_at_range_end=None) -> np.ndarray:
        """Return the slots (n_slots,) for padded normalised coefficients (n, D + 1, J).

        See :func:`critical_slots`; the neutral point is the middle of the first grid
        interval.
        """
        neutral = 0.5 / (self.grid.size - 1)
        return critical_slots(
            self.degrees, self.slot_counts, coefficients, neutral, knots_at_range_end
        )


def critical_slots(
    degrees, slot_counts, coefficients: np.ndarray, neutral: float, knots_at_range_end=None
) -> np.ndarray:
    """Return the slots, in ``slot_counts`` order, for padded coefficients (n, D + 1, J).

    Each slot is the real part of one root of p_k^(r+1) (``slot_counts`` lists
    (segment, order, count)); roots whose real part is outside (0, 1) get the
    ``neutral`` interior point (any s in [0, 1] is a valid point).
    ``knots_at_range_end`` (n + 1, J) of bool marks the key points on a joint-range
    end (:func:`knots_at_range_end`): an angle slot within ``KNOT_EDGE`` of such a
    knot gets the neutral point too (see there).
    """
    values = []
    for segment, order, _count in slot_counts:
        degree = degrees[segment]
        powers_last = coefficients[segment, : degree + 1].T  # (J, degree + 1)
        slope = derivative(powers_last, order + 1)  # (J, count + 1)
        roots = companion_roots(slope)  # (J, count)
        real = np.real(roots)
        inside = (real > 0.0) & (real < 1.0) & np.isfinite(real)
        if order == ANGLE_ORDER and knots_at_range_end is not None:
            start, end = knots_at_range_end[segment], knots_at_range_end[segment + 1]
            inside &= ~(start[:, None] & (real < KNOT_EDGE))
            inside &= ~(end[:, None] & (real > 1.0 - KNOT_EDGE))
        values.append(np.where(inside, real, neutral).ravel())
    return np.concatenate(values) if values else np.zeros(0)


#: A key point this close to a joint-range end, relative to the range's width, is on it.
KNOT_AT_RANGE_END_REL = 1e-6

#: Distance in s from such a key point inside which its segments' angle slots are neutral.
KNOT_EDGE = 1e-6


def knots_at_range_end(knots_rad: np.ndarray, joint_limits_rad) -> np.ndarray:
    """Mark the key points (n + 1, J) on an end of the joint range (to 1e-6 of its width).

    Next to such a knot, q' has roots (split multiple roots at a path end, or the stop
    the range forces at an interior knot), and the angle row of their slots is the
    knot's angle, fixed by the path: a row whose gradient is rounding noise and whose
    value sits on the bound. IPOPT stalled on it (slacks pinned, iteration cap) and
    certified up to 1 % above the optimum. Such slots get the neutral point instead,
    still a valid point, so the NLP stays a relaxation. The overshoot left free within
    KNOT_EDGE of the knot is O(KNOT_EDGE^2) of the angle's curvature, far below the
    certificate's tolerance, which judges it anyway. A task with such a knot is also
    solved with :data:`RANGE_END_OPTIONS`. Every other task is unchanged.
    """
    lower, upper = (float(v) for v in joint_limits_rad)
    margin = KNOT_AT_RANGE_END_REL * (upper - lower)
    knots = np.asarray(knots_rad, dtype=float)
    return (knots - lower <= margin) | (upper - knots <= margin)


def _derivative_at(coeffs, order: int, s):
    """CasADi expression of p^(order)(s), elementwise over the columns of ``s``.

    ``coeffs`` (D + 1, J) holds one polynomial per column (lowest power first) and
    ``s`` (K, J) the points, column j for polynomial j; returns (K, J). Horner's
    scheme, one whole-matrix operation per power: building the NLP is a few hundred
    CasADi calls instead of one per row and power.
    """
    s = s if isinstance(s, ca.SX) else ca.SX(s)  # a number: one point
    degree = coeffs.shape[0] - 1
    if order > degree:
        return ca.SX.zeros(s.shape)
    rows = s.shape[0]
    total = ca.repmat(falling_factorial(degree, order) * coeffs[degree, :], rows, 1)
    for m in range(degree - 1, order - 1, -1):
        total = total * s + ca.repmat(falling_factorial(m, order) * coeffs[m, :], rows, 1)
    return total


#: Half-width cap of the window a corrected slot may move in (see :func:`_corrected_point`).
SLOT_WINDOW = 0.25


def _corrected_point(coeffs, order: int, slot):
    """A point near ``slot`` that follows the peak of p^(order) as the variables move.

    One safeguarded Newton step on p^(order+1)(s) = 0 from the slot (a parameter, the
    critical point of the previous iterate): delta = -p' p'' / (p''^2 + eps^2) in the
    current variables. Evaluating the row there gives the local peak to second order
    (p(s*) - p(sigma) = O(delta^2) is what a fixed slot misses), so the exchange
    converges in fewer rounds also when a time bound is active. The step is squashed by
    tanh into (sigma - w, sigma + w) with w = min(sigma, 1 - sigma, SLOT_WINDOW), so the
    point stays in [0, 1] for every value of the variables: the row is still the
    limit at *some* point of the segment, a necessary condition, and the NLP remains a
    relaxation of the continuous problem.
    """
    slope = _derivative_at(coeffs, order + 1, slot)
    curvature = _derivative_at(coeffs, order + 2, slot)
    step = -slope * curvature / (curvature**2 + 1e-18)
    window = ca.fmin(ca.fmin(slot, 1.0 - slot), SLOT_WINDOW)
    return slot + window * ca.tanh(step / window)


def _grid_values(coeffs, order: int, points, time):
    """p^(r)(s) / t^r at the fixed points, (P, J): one product with a constant matrix."""
    degree = coeffs.shape[0] - 1
    basis = np.array([derivative_row(degree, order, s) for s in points])
    return _in_time(ca.mtimes(ca.DM(basis), coeffs), order, time)


def _grid_points(degree: int, order: int, segment: int, n_segments: int, grid) -> list[float]:
    """Fixed points for (segment, order): the grid, minus rows that are zero or duplicated.

    The angle (order 0) is pinned to the knots at s = 0 and 1 by the equalities, so only
    interior points constrain it. Velocity and acceleration are continuous (C2) and
    zero at the path ends, so s = 0 repeats the previous segment's s = 1 (or is zero)
    and s = 1 of the last segment is zero: dropping them avoids linearly dependent
    active constraints. Jerk jumps at the knots and keeps both end points. A linear
    p^(r) peaks at its end points only; a constant one needs a single point.
    """
    points = list(grid)
    if order == ANGLE_ORDER:
        return [s for s in points if 0.0 < s < 1.0] if degree > 1 else []
    if order > degree:
        return []
    if order == degree:
        return [0.5]
    if degree - order == 1:
        points = [0.0, 1.0]
    if order <= 2:
        points = [s for s in points if s != 0.0]
        if segment == n_segments - 1:
            points = [s for s in points if s != 1.0]
    return points


@dataclass
class _Rows:
    """Constraint rows under construction with their (order, joint, layer) labels."""

    expressions: list = field(default_factory=list)
    order: list = field(default_factory=list)
    joint: list = field(default_factory=list)
    layer: list = field(default_factory=list)

    def add_block(self, values, order: int, layer: int) -> None:
        """Add the rows of ``values`` (K, J), joint after joint (column-major)."""
        count, joints = values.shape
        self.expressions.append(ca.vec(values))
        self.order.extend([order] * (count * joints))
        self.joint.extend(np.repeat(np.arange(joints), count).tolist())
        self.layer.extend([layer] * (count * joints))

    def extend(self, other: _Rows) -> None:
        for name in ("expressions", "order", "joint", "layer"):
            getattr(self, name).extend(getattr(other, name))


def _row_value(segment_coeffs, order: int, s, time):
    """p^(r)(s) / t^r, the physical derivative (the angle itself for order 0), (K, J).

    One two-sided row per point, |p^(r)(s) / t_k^r| <= L: IPOPT gives it a single slack,
    half the rows of the polynomial pair -L t^r <= p^(r) <= L t^r; t_k is bounded away
    from 0, so the division is smooth.
    """
    return _in_time(_derivative_at(segment_coeffs, order, s), order, time)


def _in_time(value, order: int, time):
    """d^r q / d tau^r = p^(r)(s) / t^r from the normalised derivative (the angle as it is)."""
    return value if order == ANGLE_ORDER else value / time**order


def limit_rows(structure, times, coeffs, row_orders, grid, layers: int, slot_correction: bool):
    """The limit and range rows of the NLP: (rows, slot symbols by layer, slot_counts).

    ``coeffs`` (N, J) are the stacked normalised coefficients, variables of the NLP or
    any expression in the times; the fixed grid rows come first, then one block of
    slot rows per layer.
    """
    degrees, offsets, n = structure.degrees, structure.offsets, structure.n_segments
    joints = coeffs.shape[1]
    fixed = _Rows()
    layer_rows = [_Rows() for _ in range(layers)]
    slot_symbols: list[list] = [[] for _ in range(layers)]
    slot_counts = []
    for k, degree in enumerate(degrees):
        seg = coeffs[offsets[k] : offsets[k + 1], :]
        for r in row_orders:
            count = max(degree - r - 1, 0)
            slots = [
                ca.SX.sym(f"slots_l{layer}_s{k}_r{r}", count, joints) for layer in range(layers)
            ]
            if count:
                for layer in range(layers):
                    slot_symbols[layer].append(ca.vec(slots[layer]))
                slot_counts.append((k, r, count))
            points = _grid_points(degree, r, k, n, grid)
            if points:
                fixed.add_block(_grid_values(seg, r, points, times[k]), r, -1)
            for layer in range(layers if count else 0):
                point = slots[layer]
                if slot_correction:
                    point = _corrected_point(seg, r, point)
                layer_rows[layer].add_block(_row_value(seg, r, point, times[k]), r, layer)
    # Slot rows come last, layer after layer, so the loop can shift the multipliers of
    # one layer's block onto the next when it drops the oldest layer.
    rows = fixed
    for block in layer_rows:
        rows.extend(block)
    return rows, slot_symbols, slot_counts


def build_segment_time_nlp(
    degrees,
    active_orders,
    n_joints: int = 3,
    n_grid_intervals: int = DEFAULT_GRID_INTERVALS,
    n_slot_layers: int = DEFAULT_SLOT_LAYERS,
    slot_correction: bool = True,
    relaxed_bounds: bool = False,
) -> SegmentTimeNLP:
    """Return a freshly built :class:`SegmentTimeNLP` (IPOPT, exact Hessian).

    Parameters
    ----------
    degrees : sequence of int (n,)
    active_orders : sequence of int, limited derivative orders among 1, 2, 3 (the
        joint-range rows, order 0, are always built)
    n_joints : int
    n_grid_intervals : int, the fixed grid is s = i / n_grid_intervals
    n_slot_layers : int, >= 1, how many rounds of critical points can stay constrained
    slot_correction : bool, evaluate slot rows at :func:`_corrected_point` (True) or at
        the slot itself (False, the first-order exchange)
    relaxed_bounds : bool, IPOPT with :data:`RANGE_END_OPTIONS` (for a task with a key
        point on a joint-range end)
    """
    start = time.perf_counter()
    structure = spline_structure(tuple(degrees))
    degrees = structure.degrees
    active_orders = tuple(sorted(set(int(r) for r in active_orders)))
    row_orders = (ANGLE_ORDER, *active_orders)
    n, joints = structure.n_segments, int(n_joints)
    grid = np.linspace(0.0, 1.0, int(n_grid_intervals) + 1)
    layers = int(n_slot_layers)

    times = ca.SX.sym("segment_times_s", n)
    coeffs = ca.SX.sym("coefficients", structure.n_unknowns, joints)
    knots = ca.SX.sym("knots_rad", n + 1, joints)
    equalities = ca.vec(symbolic_condition_residual(structure, times, coeffs, knots))

    rows, slot_symbols, slot_counts = limit_rows(
        structure, times, coeffs, row_orders, grid, layers, slot_correction
    )

    x = ca.vertcat(times, ca.vec(coeffs))
    p = ca.vertcat(ca.vec(knots), *(sym for layer in slot_symbols for sym in layer))
    nlp = {"x": x, "p": p, "f": ca.sum1(times), "g": ca.vertcat(equalities, *rows.expressions)}
    extra = RANGE_END_OPTIONS if relaxed_bounds else {}
    cold_solver, warm_solver = cold_and_warm_solvers("segment_time_nlp", nlp, extra)
    built = SegmentTimeNLP(
        degrees=degrees,
        active_orders=active_orders,
        n_joints=joints,
        grid=grid,
        solver=cold_solver,
        warm_solver=warm_solver,
        row_order=np.array(rows.order, dtype=int),
        row_joint=np.array(rows.joint, dtype=int),
        row_layer=np.array(rows.layer, dtype=int),
        n_equalities=structure.n_unknowns * joints,
        slot_counts=tuple(slot_counts),
        n_slot_layers=layers,
        build_time_s=time.perf_counter() - start,
        options={
            "cold": {**IPOPT_OPTIONS, **extra},
            "warm": {**IPOPT_OPTIONS, **extra, **WARM_START_OPTIONS},
        },
        slot_correction=bool(slot_correction),
    )
    logger.debug(
        "built segment-time NLP %s orders %s: %d variables, %d constraints, %.3f s",
        "-".join(map(str, degrees)),
        active_orders,
        x.numel(),
        built.n_constraints,
        built.build_time_s,
    )
    return built


@lru_cache(maxsize=128)
def cached_segment_time_nlp(
    degrees: tuple[int, ...],
    active_orders: tuple[int, ...],
    n_joints: int = 3,
    n_grid_intervals: int = DEFAULT_GRID_INTERVALS,
    n_slot_layers: int = DEFAULT_SLOT_LAYERS,
    slot_correction: bool = True,
    relaxed_bounds: bool = False,
) -> SegmentTimeNLP:
    """Return the built NLP for this shape, building it on first use only."""
    return build_segment_time_nlp(
        degrees,
        active_orders,
        n_joints,
        n_grid_intervals,
        n_slot_layers,
        slot_correction,
        relaxed_bounds,
    )
