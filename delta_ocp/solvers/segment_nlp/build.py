"""The segment-time NLP in CasADi, built once per (degrees, active limits, joints) and cached.

Decision variables are the segment times t (n) and the stacked normalised
coefficients C (N x J). The spline conditions are the same A0/A1/A2 structure
as :mod:`delta_ocp.spline_system`, with each continuity row multiplied by
t_{k+1} (velocity) or t_{k+1}^2 (acceleration) so that every constraint is a
polynomial in (t, C):

    t_{k+1} p_k'(1) - t_k p_{k+1}'(0) = 0,   t_{k+1}^2 p_k''(1) - t_k^2 p_{k+1}''(0) = 0.

A limit L on derivative r of segment k at a point s in [0, 1] is one two-sided row

    -L <= p_k^(r)(s) / t_k^r <= L.

The points are a fixed uniform grid per segment plus *slots*, NLP parameters,
one per complex root of p_k^(r+1) (deg_k - r - 1 of them per segment, joint and
order): the solve loop fills them with the real parts of those roots, so every
interior maximum of |p_k^(r)| of the current iterate is constrained. Any s in
[0, 1] gives a valid (necessary) constraint, so a slot can never cut off a
feasible point; certification is left to the exact checker.
Knots and slots are parameters and the limits are row bounds, so one built
solver serves every problem of the same shape.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from ...trajectory.polynomial import companion_roots, derivative, falling_factorial
from ...trajectory.spline_system import spline_structure

__all__ = [
    "DEFAULT_GRID_INTERVALS",
    "DEFAULT_SLOT_LAYERS",
    "IPOPT_OPTIONS",
    "WARM_START_OPTIONS",
    "SegmentTimeNLP",
    "build_segment_time_nlp",
    "cached_segment_time_nlp",
]

logger = logging.getLogger(__name__)

#: Uniform grid s = i / DEFAULT_GRID_INTERVALS per segment (0, 1 and 6 interior points).
DEFAULT_GRID_INTERVALS = 7

#: Rounds of critical points kept as constraints (also the default round cap). One layer
#: alone can cycle: a peak whose slot moves to the other local maximum is released and
#: comes back next round. Keeping every round's points makes the exchange a cutting-plane
#: method (the constraint set only grows); measured on 250 random problems, two layers
#: left 3 of them up to 0.1 % above the best PSO result, ten left none.
DEFAULT_SLOT_LAYERS = 10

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
WARM_START_OPTIONS: dict = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.mu_init": 1e-9,
}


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
    row_order, row_joint : ndarray of int (m - N J,), derivative order and joint of each
        limit row (the rows after the N J equalities)
    n_equalities : int, N * J
    slot_counts : tuple of (segment, order, count), in parameter order; each count is
        repeated for every joint (joint-major inside a (segment, order) block)
    n_slot_layers : int, copies of the slots, oldest first: layer i holds the critical
        points found at exchange round i (the whole set stays constrained, so the
        exchange cannot cycle); their rows are the last ones, one block per layer
    build_time_s : float, wall time of building the solver
    options : dict, the nlpsol options used
    """

    degrees: tuple[int, ...]
    active_orders: tuple[int, ...]
    n_joints: int
    grid: np.ndarray
    solver: ca.Function
    warm_solver: ca.Function
    row_order: np.ndarray
    row_joint: np.ndarray
    n_equalities: int
    slot_counts: tuple[tuple[int, int, int], ...]
    n_slot_layers: int
    build_time_s: float
    options: dict = field(default_factory=dict)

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

    def pack_x(self, segment_times_s: np.ndarray, stacked_coefficients: np.ndarray) -> np.ndarray:
        """Return the decision vector from t (n,) and stacked coefficients C (N, J)."""
        return np.concatenate([segment_times_s, np.ravel(stacked_coefficients, order="F")])

    def unpack_times(self, x: np.ndarray) -> np.ndarray:
        """Return the segment times (n,) from a decision vector."""
        return np.asarray(x, dtype=float).ravel()[: self.n_segments]

    def pack_parameters(self, knots_rad: np.ndarray, slot_layers) -> np.ndarray:
        """Return the parameter vector from knots (n + 1, J) and n_slot_layers slot vectors.

        ``slot_layers`` is oldest first; each is a (n_slots,) vector.
        """
        if len(slot_layers) != self.n_slot_layers:
            raise ValueError(f"{self.n_slot_layers} slot layers expected, got {len(slot_layers)}")
        return np.concatenate([np.ravel(knots_rad, order="F"), *map(np.ravel, slot_layers)])

    def constraint_bounds(self, limits) -> tuple[np.ndarray, np.ndarray]:
        """Return (lbg, ubg), shape (m,), for ``limits`` (KinematicLimits or order -> (J,))."""
        table = np.zeros((4, self.n_joints))
        for order in self.active_orders:
            table[order] = np.asarray(limits.by_order(order), dtype=float)
        bound = table[self.row_order, self.row_joint]
        zeros = np.zeros(self.n_equalities)
        return np.concatenate([zeros, -bound]), np.concatenate([zeros, bound])

    def slot_values(self, coefficients: np.ndarray) -> np.ndarray:
        """Return the slots (n_slots,) for padded normalised coefficients (n, D + 1, J).

        Each slot is the real part of one root of p_k^(r+1); roots whose real part is
        outside (0, 1) get a neutral interior point (any s in [0, 1] is a valid point).
        """
        neutral = 0.5 / (self.grid.size - 1)
        values = []
        for segment, order, _count in self.slot_counts:
            degree = self.degrees[segment]
            powers_last = coefficients[segment, : degree + 1].T  # (J, degree + 1)
            slope = derivative(powers_last, order + 1)  # (J, count + 1)
            roots = companion_roots(slope)  # (J, count)
            real = np.real(roots)
            inside = (real > 0.0) & (real < 1.0) & np.isfinite(real)
            values.append(np.where(inside, real, neutral).ravel())
        return np.concatenate(values) if values else np.zeros(0)


def _derivative_at(coeffs, order: int, s):
    """CasADi expression of p^(order)(s) for the symbolic coefficient column ``coeffs``."""
    total = 0
    for m in range(order, coeffs.shape[0]):
        total = total + falling_factorial(m, order) * coeffs[m] * s ** (m - order)
    return total


def _grid_points(degree: int, order: int, segment: int, n_segments: int, grid) -> list[float]:
    """Fixed points for (segment, order): the grid, minus rows that are zero or duplicated.

    Velocity and acceleration are continuous (C2) and zero at the path ends, so s = 0
    repeats the previous segment's s = 1 (or is zero) and s = 1 of the last segment is
    zero: dropping them avoids linearly dependent active constraints. Jerk jumps at the
    knots and keeps both end points. A linear p^(r) peaks at its end points only; a
    constant one needs a single point.
    """
    points = list(grid)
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


def build_segment_time_nlp(
    degrees,
    active_orders,
    n_joints: int = 3,
    n_grid_intervals: int = DEFAULT_GRID_INTERVALS,
    n_slot_layers: int = DEFAULT_SLOT_LAYERS,
) -> SegmentTimeNLP:
    """Return a freshly built :class:`SegmentTimeNLP` (IPOPT, exact Hessian).

    Parameters
    ----------
    degrees : sequence of int (n,)
    active_orders : sequence of int, limited derivative orders among 1, 2, 3
    n_joints : int
    n_grid_intervals : int, the fixed grid is s = i / n_grid_intervals
    n_slot_layers : int, >= 1, how many rounds of critical points stay constrained
    """
    start = time.perf_counter()
    structure = spline_structure(tuple(degrees))
    degrees = structure.degrees
    active_orders = tuple(sorted(set(int(r) for r in active_orders)))
    n, size, joints = structure.n_segments, structure.n_unknowns, int(n_joints)
    offsets = structure.offsets
    grid = np.linspace(0.0, 1.0, int(n_grid_intervals) + 1)

    times = ca.SX.sym("segment_times_s", n)
    coeffs = ca.SX.sym("coefficients", size, joints)
    knots = ca.SX.sym("knots_rad", n + 1, joints)

    # Spline conditions with the continuity rows multiplied out of the ratios.
    matrix = ca.SX(ca.DM(structure.a0))
    for k in range(n - 1):
        for power, part in ((1, structure.a1[k]), (2, structure.a2[k])):
            for row in np.flatnonzero(np.any(part != 0.0, axis=1)):
                matrix[row, :] = times[k + 1] ** power * ca.DM(
                    structure.a0[row : row + 1, :]
                ) + times[k] ** power * ca.DM(part[row : row + 1, :])
    residual = matrix @ coeffs - ca.DM(structure.select) @ knots
    rows = [ca.vec(residual)]

    layers = int(n_slot_layers)
    slot_symbols: list[list] = [[] for _ in range(layers)]
    slot_counts = []
    row_order, row_joint = [], []
    layer_rows: list[list] = [[] for _ in range(layers)]
    layer_meta: list[list] = [[] for _ in range(layers)]
    for k, degree in enumerate(degrees):
        seg = coeffs[offsets[k] : offsets[k + 1], :]
        for r in active_orders:
            count = max(degree - r - 1, 0)
            slots = [
                ca.SX.sym(f"slots_layer{layer}_seg{k}_order{r}", count, joints)
                for layer in range(layers)
            ]
            if count:
                for layer in range(layers):
                    slot_symbols[layer].append(ca.vec(slots[layer]))
                slot_counts.append((k, r, count))
            # One two-sided row per point, |p^(r)(s) / t_k^r| <= L: IPOPT gives it a single
            # slack, half the rows of the polynomial pair -L t^r <= p^(r) <= L t^r; t_k is
            # bounded away from 0, so the division is smooth.
            scale = 1.0 / times[k] ** r
            for j in range(joints):
                for s in _grid_points(degree, r, k, n, grid):
                    rows.append(_derivative_at(seg[:, j], r, s) * scale)
                    row_order.append(r)
                    row_joint.append(j)
                for layer in range(layers):
                    for i in range(count):
                        point = slots[layer][i, j]
                        layer_rows[layer].append(_derivative_at(seg[:, j], r, point) * scale)
                        layer_meta[layer].append((r, j))
    # Slot rows come last, layer after layer: the NLP with k + 1 layers extends the one
    # with k by one block of rows, so the exchange loop can carry its multipliers over.
    for layer in range(layers):
        rows.extend(layer_rows[layer])
        row_order.extend(r for r, _ in layer_meta[layer])
        row_joint.extend(j for _, j in layer_meta[layer])

    x = ca.vertcat(times, ca.vec(coeffs))
    p = ca.vertcat(ca.vec(knots), *(sym for layer in slot_symbols for sym in layer))
    nlp = {"x": x, "p": p, "f": ca.sum1(times), "g": ca.vertcat(*rows)}
    solver = ca.nlpsol("segment_time_nlp", "ipopt", nlp, dict(IPOPT_OPTIONS))
    warm_solver = ca.nlpsol(
        "segment_time_nlp_warm", "ipopt", nlp, {**IPOPT_OPTIONS, **WARM_START_OPTIONS}
    )
    built = SegmentTimeNLP(
        degrees=degrees,
        active_orders=active_orders,
        n_joints=joints,
        grid=grid,
        solver=solver,
        warm_solver=warm_solver,
        row_order=np.array(row_order, dtype=int),
        row_joint=np.array(row_joint, dtype=int),
        n_equalities=size * joints,
        slot_counts=tuple(slot_counts),
        n_slot_layers=layers,
        build_time_s=time.perf_counter() - start,
        options={"cold": dict(IPOPT_OPTIONS), "warm": {**IPOPT_OPTIONS, **WARM_START_OPTIONS}},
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
) -> SegmentTimeNLP:
    """Return the built NLP for this shape, building it on first use only."""
    return build_segment_time_nlp(degrees, active_orders, n_joints, n_grid_intervals, n_slot_layers)
