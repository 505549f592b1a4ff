"""The segment-time NLP with more decision variables: free coefficients, free key points, clearance.

The plain NLP (:mod:`.build`) takes the segment times t and the coefficients C of a
square family (4-3-3-4, ...): C is fixed by t through the equalities. Here

- the family may have free coefficients (4-4-4-4, 4-5-5-4, 5-5-5-5): the equalities
  are the m = 4 n + 2 conditions per joint and the remaining N - m coefficient
  directions are free decision variables (IPOPT minimises the total time over t and C);
- key points may move: the mid key point by an offset d in a box, the two lift points
  by a height h along the lift direction in an interval. Their joint values are tied
  to them by the **symbolic inverse kinematics** (``build_ik_function``) inside the
  NLP, so the conditions read M(t) C = S K(d, h), with K the knots;
- a clearance plane (``problem.clearance``) is imposed through the **symbolic forward
  kinematics** at ``n_clearance_points`` uniform points of every covered segment,
  (FK(q(s)) - point) . normal >= 0, plus one slot per segment and exchange round at the
  closest approach the dense check (1,001 points per segment) found in that round. The
  margin is reported (``delta_ocp.analysis.cartesian``), not certified.

The rate limits and the joint range are the same rows as in :mod:`.build` (its helpers:
the fixed grid and slot rows at critical points of earlier iterates, the exchange
loop of :mod:`.extended_solve` filling them), plus the joint range at every moved knot.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...robot.geometry import DeltaGeometry
from ...robot.kinematics_symbolic import build_fk_function, build_ik_function
from ...trajectory.spline_system import condition_rows, symbolic_condition_residual
from .build import (
    ANGLE_ORDER,
    _grid_points,
    _row_value,
    cold_and_warm_solvers,
    critical_slots,
)

__all__ = ["ExtendedNLP", "ExtendedShape", "cached_extended_nlp"]


@dataclass(frozen=True)
class ExtendedShape:
    """Everything the built NLP depends on (hashable: the cache key).

    ``via_point`` is the index of the key point moved in a 3-D box (None: fixed);
    ``lift_points`` the indices moved along the lift direction; ``clearance_segments``
    the segments whose points must clear the plane.
    """

    degrees: tuple[int, ...]
    active_orders: tuple[int, ...]
    geometry: DeltaGeometry
    n_grid_intervals: int = 7
    n_slot_layers: int = 12
    via_point: int | None = None
    lift_points: tuple[int, ...] = ()
    clearance_segments: tuple[int, ...] = ()
    n_clearance_points: int = 24
    n_joints: int = 3

    @property
    def n_segments(self) -> int:
        return len(self.degrees)


@dataclass(frozen=True)
class ExtendedNLP:
    """A built solver and how to pack its vectors (see :class:`ExtendedShape`).

    x = [t (n), vec(C) (N J, column-major), d (3 if a via point), h (one per lift point)];
    p = [vec(knots) ((n+1) J), vec(key points) ((n+1) 3), lift direction (3),
    clearance point (3), clearance normal (3), slots (n_slot_layers x n_slots),
    clearance slots (covered segments x n_slot_layers, column-major)].
    Rows: the m J equalities, then labelled inequality rows (``row_kind``: "rate"
    rows carry (order, joint, layer), "knot_range" rows the joint of a moved knot,
    "clearance" rows are >= 0).
    """

    shape: ExtendedShape
    solver: ca.Function
    warm_solver: ca.Function
    n_unknowns: int
    offsets: tuple[int, ...]
    n_equalities: int
    row_kind: tuple[str, ...]
    row_order: np.ndarray
    row_joint: np.ndarray
    row_layer: np.ndarray
    slot_counts: tuple[tuple[int, int, int], ...]
    build_time_s: float

    @property
    def n_slots(self) -> int:
        return sum(count for _, _, count in self.slot_counts) * self.shape.n_joints

    @property
    def n_constraints(self) -> int:
        return self.n_equalities + len(self.row_kind)

    @property
    def n_offsets(self) -> int:
        """Key-point decision variables: 3 for a via point plus one per lift point."""
        return 3 * (self.shape.via_point is not None) + len(self.shape.lift_points)

    def pack_x(self, times, stacked, via_offset=None, lift_offsets=None) -> np.ndarray:
        parts = [np.asarray(times, float), np.ravel(stacked, order="F")]
        if self.shape.via_point is not None:
            parts.append(np.zeros(3) if via_offset is None else np.asarray(via_offset, float))
        if self.shape.lift_points:
            lifts = np.zeros(len(self.shape.lift_points)) if lift_offsets is None else lift_offsets
            parts.append(np.asarray(lifts, float))
        return np.concatenate(parts)

    def unpack(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (t (n,), C (N, J), d (3,) or empty, h (L,) or empty)."""
        x = np.asarray(x, dtype=float).ravel()
        n, size, joints = self.shape.n_segments, self.n_unknowns, self.shape.n_joints
        times = x[:n]
        stacked = x[n : n + size * joints].reshape(size, joints, order="F")
        rest = x[n + size * joints :]
        via = rest[:3] if self.shape.via_point is not None else rest[:0]
        lifts = rest[via.size :]
        return times, stacked, via, lifts

    def pack_parameters(
        self, knots, key_points, lift_direction, clearance, layers, clearance_layers=()
    ) -> np.ndarray:
        """The parameter vector; ``clearance_layers`` (each (n covered segments,)) in s."""
        unused = [np.full(self.n_slots, 0.5)] * (self.shape.n_slot_layers - len(layers))
        point, normal = (np.zeros(3), np.zeros(3)) if clearance is None else clearance
        n_clear = len(self.shape.clearance_segments)
        slots = np.full((n_clear, self.shape.n_slot_layers), 0.5)
        for i, values in enumerate(clearance_layers):
            slots[:, i] = values
        return np.concatenate(
            [
                np.ravel(knots, order="F"),
                np.ravel(key_points, order="F"),
                np.asarray(lift_direction, float),
                np.asarray(point, float),
                np.asarray(normal, float),
                *map(np.ravel, layers),
                *unused,
                np.ravel(slots, order="F"),
            ]
        )

    def constraint_bounds(self, limits, joint_limits_rad, n_layers: int):
        """(lbg, ubg): rates and range as in :mod:`.build`, clearance >= 0, unused layers free."""
        joints = self.shape.n_joints
        low, high = np.zeros((4, joints)), np.zeros((4, joints))
        low[ANGLE_ORDER], high[ANGLE_ORDER] = (float(v) for v in joint_limits_rad)
        for order in self.shape.active_orders:
            bound = np.asarray(limits.by_order(order), dtype=float)
            low[order], high[order] = -bound, bound
        lower = low[self.row_order, self.row_joint]
        upper = high[self.row_order, self.row_joint]
        clearance = np.array([kind == "clearance" for kind in self.row_kind], dtype=bool)
        lower[clearance], upper[clearance] = 0.0, np.inf
        unused = self.row_layer >= n_layers
        lower[unused], upper[unused] = -np.inf, np.inf
        zeros = np.zeros(self.n_equalities)
        return np.concatenate([zeros, lower]), np.concatenate([zeros, upper])

    def padded(self, stacked) -> np.ndarray:
        """(n, D + 1, J) normalised coefficients from the stacked (N, J)."""
        degrees = self.shape.degrees
        out = np.zeros((len(degrees), max(degrees) + 1, stacked.shape[1]))
        for k, degree in enumerate(degrees):
            out[k, : degree + 1] = stacked[self.offsets[k] : self.offsets[k + 1]]
        return out

    def slot_values(self, padded) -> np.ndarray:
        """The slots of :func:`.build.critical_slots` (no key point judged on a range end).

        The moved key points are decision variables here, so their angle rows are not
        fixed by the path; the range-end rule of the plain NLP has no failing case here.
        """
        neutral = 0.5 / self.shape.n_grid_intervals
        return critical_slots(self.shape.degrees, self.slot_counts, padded, neutral)


def _polynomial_at(coeffs, s):
    """The symbolic column ``coeffs`` evaluated at a numeric s."""
    return sum(coeffs[m] * s**m for m in range(coeffs.shape[0]))


def _knots(shape: ExtendedShape, knot_param, key_points, lift_direction, offsets):
    """Symbolic knots: parameters, except the moved key points' rows, IK of the moved point."""
    ik = build_ik_function(shape.geometry)
    rows = [knot_param[i, :] for i in range(shape.n_segments + 1)]
    moved = []
    cursor = 0
    if shape.via_point is not None:
        point = key_points[shape.via_point, :].T + offsets[0:3]
        rows[shape.via_point] = ik(point).T
        moved.append(shape.via_point)
        cursor = 3
    for i in shape.lift_points:
        point = key_points[i, :].T + offsets[cursor] * lift_direction
        rows[i] = ik(point).T
        moved.append(i)
        cursor += 1
    return ca.vertcat(*rows), moved


def build_extended_nlp(shape: ExtendedShape) -> ExtendedNLP:
    """Return a freshly built :class:`ExtendedNLP` (IPOPT, exact Hessian)."""
    start = time.perf_counter()
    structure = condition_rows(shape.degrees)
    n, joints, offsets = shape.n_segments, shape.n_joints, structure.offsets
    size = offsets[-1]
    grid = np.linspace(0.0, 1.0, shape.n_grid_intervals + 1)
    n_offsets = 3 * (shape.via_point is not None) + len(shape.lift_points)

    times = ca.SX.sym("segment_times_s", n)
    coeffs = ca.SX.sym("coefficients", size, joints)
    offset_vars = ca.SX.sym("key_point_offsets_mm", n_offsets)
    knot_param = ca.SX.sym("knots_rad", n + 1, joints)
    key_points = ca.SX.sym("key_points_mm", n + 1, 3)
    lift_direction = ca.SX.sym("lift_direction", 3)
    plane_point = ca.SX.sym("clearance_point_mm", 3)
    plane_normal = ca.SX.sym("clearance_normal", 3)
    knots, moved = _knots(shape, knot_param, key_points, lift_direction, offset_vars)
    equalities = ca.vec(symbolic_condition_residual(structure, times, coeffs, knots))

    kinds, orders, rows_joint, layers_of, expressions = [], [], [], [], []

    def add(expression, kind, order, joint, layer):
        expressions.append(expression)
        kinds.append(kind)
        orders.append(order)
        rows_joint.append(joint)
        layers_of.append(layer)

    slot_symbols = [[] for _ in range(shape.n_slot_layers)]
    slot_counts, layer_rows = [], [[] for _ in range(shape.n_slot_layers)]
    for k, degree in enumerate(shape.degrees):
        seg = coeffs[offsets[k] : offsets[k + 1], :]
        for r in (ANGLE_ORDER, *shape.active_orders):
            count = max(degree - r - 1, 0)
            slots = [
                ca.SX.sym(f"s_l{i}_k{k}_r{r}", count, joints) for i in range(len(slot_symbols))
            ]
            if count:
                for i, symbol in enumerate(slots):
                    slot_symbols[i].append(ca.vec(symbol))
                slot_counts.append((k, r, count))
            for j in range(joints):
                for s in _grid_points(degree, r, k, n, grid):
                    add(_row_value(seg[:, j], r, s, times[k]), "rate", r, j, -1)
                for i, symbol in enumerate(slots):
                    for c in range(count):
                        row = _row_value(seg[:, j], r, symbol[c, j], times[k])
                        layer_rows[i].append((row, r, j))
    for i in moved:  # a moved knot must itself lie in the joint range
        for j in range(joints):
            add(knots[i, j], "knot_range", ANGLE_ORDER, j, -1)
    n_clear = len(shape.clearance_segments)
    clearance_slots = ca.SX.sym("clearance_slots", n_clear, shape.n_slot_layers)
    if n_clear:
        fk = build_fk_function(shape.geometry)

        def distance_at(k, s):
            seg = coeffs[offsets[k] : offsets[k + 1], :]
            angles = ca.vertcat(*(_polynomial_at(seg[:, j], s) for j in range(joints)))
            return ca.dot(fk(angles) - plane_point, plane_normal)

        for k in shape.clearance_segments:
            for s in np.linspace(0.0, 1.0, shape.n_clearance_points + 1):
                add(distance_at(k, s), "clearance", ANGLE_ORDER, 0, -1)
    for i, block in enumerate(layer_rows):  # slot rows last, layer after layer
        for row, r, j in block:
            add(row, "rate", r, j, i)
        # the clearance's own slots: where the dense check found each covered segment's
        # closest approach to the plane in round i
        for c, k in enumerate(shape.clearance_segments):
            add(distance_at(k, clearance_slots[c, i]), "clearance", ANGLE_ORDER, 0, i)

    x = ca.vertcat(times, ca.vec(coeffs), offset_vars)
    slot_vector = [sym for layer in slot_symbols for sym in layer]
    p = ca.vertcat(
        ca.vec(knot_param),
        ca.vec(key_points),
        lift_direction,
        plane_point,
        plane_normal,
        *slot_vector,
        ca.vec(clearance_slots),
    )
    nlp = {"x": x, "p": p, "f": ca.sum1(times), "g": ca.vertcat(equalities, *expressions)}
    solver, warm_solver = cold_and_warm_solvers("extended_nlp", nlp)
    return ExtendedNLP(
        shape=shape,
        solver=solver,
        warm_solver=warm_solver,
        n_unknowns=size,
        offsets=tuple(offsets),
        n_equalities=int(equalities.numel()),
        row_kind=tuple(kinds),
        row_order=np.array(orders, dtype=int),
        row_joint=np.array(rows_joint, dtype=int),
        row_layer=np.array(layers_of, dtype=int),
        slot_counts=tuple(slot_counts),
        build_time_s=time.perf_counter() - start,
    )


@lru_cache(maxsize=32)
def cached_extended_nlp(shape: ExtendedShape) -> ExtendedNLP:
    """Return the built NLP of this shape, building it on first use only."""
    return build_extended_nlp(shape)
