"""The multi-phase time-optimal control problem as a CasADi ``Opti``, built once per shape.

One phase per segment of the key-point path, each with its own free duration T_k and
N equal intervals h_k = T_k / N. The states at the M + 1 nodes (M = n N) are joint
position q, velocity v and acceleration a; the nodes at phase boundaries are shared,
so the states are continuous between phases by construction. The control is the jerk,
constant on each interval, so the triple integrator integrates exactly and every
interval is a cubic:

    q_{i+1} = q_i + h v_i + h^2 (2 a_i + a_{i+1}) / 6,   v_{i+1} = v_i + h (a_i + a_{i+1}) / 2,

with the jerk (a_{i+1} - a_i) / h implied by the node accelerations (which keeps every
constraint polynomial in the decision variables and never divides by h).

Every limit holds in continuous time, not only at the nodes:

- acceleration is linear per interval, so |a_i| <= A at the nodes is exact;
- jerk is constant, |a_{i+1} - a_i| <= J h is exact (no jerk limit: the jerk is free,
  i.e. continuous piecewise-linear acceleration with no bound on its slope);
- velocity is quadratic per interval, v(s) = v_i + alpha s + beta s^2 with s in [0, 1],
  alpha = h a_i, beta = h (a_{i+1} - a_i) / 2. By Lukacs' theorem a quadratic p is >= 0
  on [0, 1] iff p(s) - lam s (1 - s) is >= 0 on the whole real line for some lam >= 0,
  i.e. iff its constant term c0 >= 0, its leading term c2 >= 0 and 4 c0 c2 >= c1^2.
  Applied to V - v(s) and V + v(s), with one lam per side, interval and joint, this is
  |v| <= V exactly on the interval (ends and interior vertex alike), as smooth
  constraints; no exchange loop, one IPOPT solve;
- joint range (``joint_range=True``): the position cubic lies in the convex hull of its
  Bernstein coefficients q_i, q_i + h v_i / 3, q_{i+1} - h v_{i+1} / 3, q_{i+1}, so
  bounding those is sufficient (a safe margin of O(h^2), binding only where the range
  is active). Those rows are a third of the problem and rarely active, so the solver
  first solves without them (a relaxation) and adds them only if the exact joint range
  of that answer is violated: a relaxation's answer that meets the range solves the
  full problem too.

A clearance plane (optional, ``clearance_segments`` non-empty) is imposed at every node
of the covered phases through the symbolic forward kinematics,
(FK(q) - point) . normal >= 0; between nodes it is checked densely afterwards (the
Cartesian path is not polynomial), and the margin is reported.

Everything is in scaled units (time T0, velocity V0, position V0 T0, acceleration
V0 / T0, jerk V0 / T0^2) so the variables are O(1); the knots, limits and range are
Opti parameters, so one built problem serves every task of the same shape
(n segments, N intervals, limited orders, J joints), cached per process.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

__all__ = ["IPOPT_DEFAULTS", "OCPTranscription", "ScaledSolution", "cached_transcription"]

#: IPOPT / nlpsol options used; the caller may override ``tol`` and ``max_iter``.
#: No bound relaxation: a relaxed bound would let the answer exceed a limit by 1e-8.
#: MUMPS with AMD ordering (pivot order 0): 0.69-0.82 x the default ordering's solve time
#: at N = 40 with the same certified times (benchmarks/bench_ocp_options.py), most of the
#: solve being MUMPS.
IPOPT_DEFAULTS: dict = {
    "expand": True,
    "print_time": False,
    "error_on_fail": False,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-10,
    "ipopt.constr_viol_tol": 1e-12,
    "ipopt.max_iter": 1000,
    "ipopt.mu_strategy": "adaptive",
    "ipopt.bound_relax_factor": 0.0,
    "ipopt.mumps_pivot_order": 0,
}

#: Smallest phase duration in scaled units (a positive floor keeps h away from 0).
MIN_PHASE_SCALED = 1e-3


@dataclass
class ScaledSolution:
    """The solution of one solve, in scaled units.

    Attributes
    ----------
    phase_durations : ndarray (n,)
    position, velocity, acceleration : ndarray (J, M + 1), node values
    return_status : str, IPOPT's
    success : bool, IPOPT's own opinion (the certificate decides feasibility)
    iterations : int
    solve_time_s : float
    """

    phase_durations: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    return_status: str
    success: bool
    iterations: int
    solve_time_s: float


class OCPTranscription:
    """The Opti problem for one shape; :meth:`solve` sets parameters and a guess, then solves."""

    def __init__(
        self,
        n_segments: int,
        n_intervals: int,
        active_orders,
        n_joints: int,
        joint_range: bool,
        ipopt_options: dict,
        clearance_segments: tuple[int, ...] = (),
        geometry=None,
    ):
        start = time.perf_counter()
        self.clearance_segments = tuple(clearance_segments)
        self.geometry = geometry
        self.n_segments = n_segments
        self.n_intervals = n_intervals
        self.active_orders = tuple(active_orders)
        self.n_joints = n_joints
        self.joint_range = joint_range
        self.n_steps = n_segments * n_intervals
        self._build()
        self._prepare(ipopt_options)
        self.build_time_s = time.perf_counter() - start

    def _build(self) -> None:
        opti = ca.Opti()
        n, big_n, joints, steps = self.n_segments, self.n_intervals, self.n_joints, self.n_steps
        self.durations = opti.variable(n)
        self.q = opti.variable(joints, steps + 1)
        self.v = opti.variable(joints, steps + 1)
        self.a = opti.variable(joints, steps + 1)
        self.lam_upper = opti.variable(joints, steps)
        self.lam_lower = opti.variable(joints, steps)
        self.knots = opti.parameter(joints, n + 1)
        self.v_max = opti.parameter(joints)
        self.a_max = opti.parameter(joints) if 2 in self.active_orders else None
        self.j_max = opti.parameter(joints) if 3 in self.active_orders else None
        self.q_range = opti.parameter(2) if self.joint_range else None

        # Interval length, one row per joint: phase k's h = T_k / N repeated N times.
        h_row = ca.horzcat(*[ca.repmat(self.durations[k] / big_n, 1, big_n) for k in range(n)])
        h = ca.repmat(h_row, joints, 1)
        q0, q1 = self.q[:, :-1], self.q[:, 1:]
        v0, v1 = self.v[:, :-1], self.v[:, 1:]
        a0, a1 = self.a[:, :-1], self.a[:, 1:]

        opti.minimize(ca.sum1(self.durations))
        opti.subject_to(self.durations >= MIN_PHASE_SCALED)
        # Exact integration of the triple integrator with constant jerk per interval.
        opti.subject_to(ca.vec(q1 - q0 - h * v0 - h**2 * (2 * a0 + a1) / 6) == 0)
        opti.subject_to(ca.vec(v1 - v0 - h * (a0 + a1) / 2) == 0)
        # Key points as hard equalities at the phase boundaries; rest (v = a = 0) at the ends.
        opti.subject_to(ca.vec(self.q[:, ::big_n] - self.knots) == 0)
        for end in (0, steps):
            opti.subject_to(self.v[:, end] == 0)
            opti.subject_to(self.a[:, end] == 0)
        self._velocity_constraints(opti, h, v0, a0, a1)
        if self.a_max is not None:
            a_bound = ca.repmat(self.a_max, 1, steps + 1)
            _bounded(opti, -a_bound, self.a, a_bound)
        if self.j_max is not None:
            j_bound = ca.repmat(self.j_max, 1, steps) * h
            _bounded(opti, -j_bound, a1 - a0, j_bound)
        if self.joint_range:
            low, high = self.q_range[0], self.q_range[1]
            for bernstein in (self.q, q0 + h * v0 / 3, q1 - h * v1 / 3):
                _bounded(opti, low, bernstein, high)
        if self.clearance_segments:
            self._clearance_constraints(opti)
        self.opti = opti

    def _clearance_constraints(self, opti) -> None:
        """(FK(q) - point) . normal >= 0 at every node of the covered phases (mm)."""
        from ...robot.kinematics_symbolic import build_fk_function

        fk = build_fk_function(self.geometry)
        self.plane_point = opti.parameter(3)
        self.plane_normal = opti.parameter(3)
        self.position_unit = opti.parameter()
        big_n = self.n_intervals
        nodes = sorted(
            {i for k in self.clearance_segments for i in range(k * big_n, (k + 1) * big_n + 1)}
        )
        for i in nodes:
            point = fk(self.q[:, i] * self.position_unit)
            opti.subject_to(ca.dot(point - self.plane_point, self.plane_normal) >= 0)

    def _velocity_constraints(self, opti, h, v0, a0, a1) -> None:
        """|v| <= V on every interval exactly, by the Lukacs certificate of V -/+ v(s) >= 0."""
        steps = self.n_steps
        v_bound_nodes = ca.repmat(self.v_max, 1, steps + 1)
        _bounded(opti, -v_bound_nodes, self.v, v_bound_nodes)
        v_bound = ca.repmat(self.v_max, 1, steps)
        linear = h * a0  # v(s) = v0 + linear s + quadratic s^2
        quadratic = h * (a1 - a0) / 2
        for sign, lam in ((1.0, self.lam_upper), (-1.0, self.lam_lower)):
            # p(s) = V - sign v(s); p(s) - lam s (1 - s) = c0 + c1 s + c2 s^2 >= 0 on R.
            c0 = v_bound - sign * v0
            c1 = -sign * linear - lam
            c2 = lam - sign * quadratic
            opti.subject_to(ca.vec(lam) >= 0)
            opti.subject_to(ca.vec(c2) >= 0)
            opti.subject_to(ca.vec(4 * c0 * c2 - c1**2) >= 0)

    def _prepare(self, ipopt_options: dict) -> None:
        """Attach IPOPT; Opti creates (and expands) the nlpsol on the first solve, once."""
        self.opti.solver("ipopt", dict(ipopt_options))

    def solve(self, scaled, guess) -> ScaledSolution:
        """Solve for ``scaled`` parameters (dict) from ``guess`` (dict of node arrays)."""
        opti = self.opti
        opti.set_value(self.knots, scaled["knots"])
        opti.set_value(self.v_max, scaled["v_max"])
        if self.a_max is not None:
            opti.set_value(self.a_max, scaled["a_max"])
        if self.j_max is not None:
            opti.set_value(self.j_max, scaled["j_max"])
        if self.joint_range:
            opti.set_value(self.q_range, scaled["q_range"])
        if self.clearance_segments:
            opti.set_value(self.plane_point, scaled["clearance_point_mm"])
            opti.set_value(self.plane_normal, scaled["clearance_normal"])
            opti.set_value(self.position_unit, scaled["position_unit_rad"])
        for variable, key in (
            (self.durations, "durations"),
            (self.q, "q"),
            (self.v, "v"),
            (self.a, "a"),
            (self.lam_upper, "lam_upper"),
            (self.lam_lower, "lam_lower"),
        ):
            opti.set_initial(variable, guess[key])
        start = time.perf_counter()
        solution = opti.solve_limited()
        elapsed = time.perf_counter() - start
        stats = opti.stats()

        def value(x):
            return np.atleast_1d(np.array(solution.value(x), dtype=float))

        return ScaledSolution(
            phase_durations=value(self.durations).ravel(),
            position=value(self.q).reshape(self.n_joints, -1),
            velocity=value(self.v).reshape(self.n_joints, -1),
            acceleration=value(self.a).reshape(self.n_joints, -1),
            return_status=str(stats.get("return_status", "")),
            success=bool(stats.get("success", False)),
            iterations=int(stats.get("iter_count", 0)),
            solve_time_s=elapsed,
        )


def _bounded(opti, low, expression, high) -> None:
    """low <= expression <= high element-wise (Opti reads matrix inequalities as definiteness)."""
    if isinstance(low, ca.MX) and low.numel() > 1:
        low = ca.vec(low)
    if isinstance(high, ca.MX) and high.numel() > 1:
        high = ca.vec(high)
    opti.subject_to(opti.bounded(low, ca.vec(expression), high))


@lru_cache(maxsize=16)
def cached_transcription(
    n_segments: int,
    n_intervals: int,
    active_orders: tuple[int, ...],
    n_joints: int,
    joint_range: bool,
    ipopt_options: tuple[tuple[str, object], ...],
    clearance_segments: tuple[int, ...] = (),
    geometry=None,
) -> OCPTranscription:
    """Return the built :class:`OCPTranscription` of this shape and IPOPT option set.

    Built once per process; ``ipopt_options`` is a tuple of (key, value) pairs (hashable);
    ``geometry`` (for the forward kinematics) matters only with ``clearance_segments``.
    """
    return OCPTranscription(
        n_segments,
        n_intervals,
        active_orders,
        n_joints,
        joint_range,
        dict(ipopt_options),
        clearance_segments,
        geometry,
    )
