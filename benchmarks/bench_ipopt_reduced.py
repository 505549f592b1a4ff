"""The segment-time NLP in the times only, against the shipped one; where IPOPT's time goes.

Run: python benchmarks/bench_ipopt_reduced.py [--variants full sx qr]

The shipped NLP (``full``) has the times and the spline coefficients as variables and
the spline conditions as equality rows. The reduced NLPs have the times only: the
coefficients are the root of the same conditions, eliminated symbolically, either by
CasADi's sparse symbolic QR on SX (``sx``) or by a linear-solver node on MX (``qr``,
CasADi's ``qr`` plugin, derivatives through it). The rows are built the same way
(``segment_nlp.build``'s row helpers), so every variant is a relaxation with the same
points, and the exchange loop is the same.

Each variant runs in its own process (OpenBLAS on one thread, as in the tests and
workers), on the paper's four cases and two seeded random tasks of 4, 8 and 16 segments
(``bench_ipopt.random_task``): the default policy and the scaled start alone (the
cheapest policy there is), each once to build and then best of two. Per group it prints
median wall time, median IPOPT iterations, and the split of the time spent inside the
IPOPT calls into function evaluations (CasADi's ``t_wall_nlp_*``) and IPOPT's own work,
with the largest relative difference of the certified totals from ``full``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

VARIANTS = ("full", "sx", "qr")
GROUPS = ("paper", "random 4", "random 8", "random 16")
#: The scaled start alone: no upper-bound start, no random starts.
SCALED_ONLY = {"include_upper_start": False, "n_random_starts": 0}


def _problems():
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_ipopt_options import _problems as problems  # the same problems

    return problems(GROUPS)


def build_reduced(
    variant,
    degrees,
    active_orders,
    n_joints=3,
    n_grid_intervals=7,
    n_slot_layers=30,
    slot_correction=True,
    relaxed_bounds=False,
):
    """A ``SegmentTimeNLP`` in the times only (``variant`` "sx" or "qr"), same rows."""
    import casadi as ca

    from delta_ocp.solvers.segment_nlp import build as B
    from delta_ocp.trajectory.spline_system import spline_structure, symbolic_condition_matrix

    start = time.perf_counter()
    structure = spline_structure(tuple(degrees))
    n, joints = structure.n_segments, int(n_joints)
    orders = tuple(sorted(set(int(r) for r in active_orders)))
    grid = np.linspace(0.0, 1.0, int(n_grid_intervals) + 1)
    times = ca.SX.sym("segment_times_s", n)
    knots = ca.SX.sym("knots_rad", n + 1, joints)
    if variant == "sx":
        matrix = symbolic_condition_matrix(structure, times)
        coeffs = ca.solve(matrix, ca.DM(structure.select) @ knots)
    else:
        coeffs = ca.SX.sym("coefficients", structure.n_unknowns, joints)
    row_orders = (B.ANGLE_ORDER, *orders)
    fixed, slot_symbols, slot_counts = B.limit_rows(
        structure, times, coeffs, row_orders, grid, int(n_slot_layers), slot_correction
    )
    p = ca.vertcat(ca.vec(knots), *(sym for layer in slot_symbols for sym in layer))
    g = ca.vertcat(*fixed.expressions)
    extra = dict(B.RANGE_END_OPTIONS) if relaxed_bounds else {}
    if variant == "sx":
        nlp = {"x": times, "p": p, "f": ca.sum1(times), "g": g}
    else:  # the rows as an SX function of (t, C, p), C from a linear-solver node on MX
        rows = ca.Function("rows", [times, coeffs, p], [g])
        matrix = ca.Function("matrix", [times], [symbolic_condition_matrix(structure, times)])
        t, q = ca.MX.sym("t", n), ca.MX.sym("p", p.shape[0])
        knots_mx = ca.reshape(q[: (n + 1) * joints], n + 1, joints)
        c = ca.solve(matrix(t), ca.DM(structure.select) @ knots_mx, "qr")
        nlp = {"x": t, "p": q, "f": ca.sum1(t), "g": rows(t, c, q)}
        extra["expand"] = False
    cold, warm = B.cold_and_warm_solvers("reduced_nlp", nlp, extra)
    return _reduced_class()(
        degrees=structure.degrees,
        active_orders=orders,
        n_joints=joints,
        grid=grid,
        solver=cold,
        warm_solver=warm,
        row_order=np.array(fixed.order, dtype=int),
        row_joint=np.array(fixed.joint, dtype=int),
        row_layer=np.array(fixed.layer, dtype=int),
        n_equalities=0,
        slot_counts=tuple(slot_counts),
        n_slot_layers=int(n_slot_layers),
        build_time_s=time.perf_counter() - start,
        slot_correction=bool(slot_correction),
    )


@lru_cache(maxsize=1)
def _reduced_class():
    """SegmentTimeNLP whose decision vector is the times alone."""
    from delta_ocp.solvers.segment_nlp.build import SegmentTimeNLP

    class ReducedNLP(SegmentTimeNLP):
        def pack_x(self, segment_times_s, stacked_coefficients):
            return np.asarray(segment_times_s, dtype=float)

    return ReducedNLP


class _Timed:
    """An nlpsol whose calls are timed and whose evaluation times are summed."""

    def __init__(self, solver, totals: dict) -> None:
        self.solver, self.totals = solver, totals

    def __call__(self, **kwargs):
        start = time.perf_counter()
        out = self.solver(**kwargs)
        self.totals["calls"] += time.perf_counter() - start
        stats = self.solver.stats()
        self.totals["evaluations"] += sum(v for k, v in stats.items() if k.startswith("t_wall_nlp"))
        return out

    def stats(self):
        return self.solver.stats()


def child(variant: str) -> None:
    import dataclasses
    import warnings

    warnings.simplefilter("ignore")
    from delta_ocp.solvers.segment_nlp import solve as S

    if variant != "full":
        S.cached_segment_time_nlp = lru_cache(maxsize=64)(
            lambda *args: build_reduced(variant, *args)
        )
    totals = {"calls": 0.0, "evaluations": 0.0}
    plain_round = S._solve_round

    def timed_round(problem, nlp, state, bounds):
        timed = dataclasses.replace(
            nlp, solver=_Timed(nlp.solver, totals), warm_solver=_Timed(nlp.warm_solver, totals)
        )
        return plain_round(problem, timed, state, bounds)

    S._solve_round = timed_round
    rows = []
    for group, problem in _problems():
        for policy, options in (("default", {}), ("scaled start", SCALED_ONLY)):
            S.solve_ipopt(problem, seed=0, **options)  # builds what it needs
            best = None
            for _ in range(2):
                totals.update(calls=0.0, evaluations=0.0)
                result = S.solve_ipopt(problem, seed=0, **options)
                row = {
                    "group": group,
                    "policy": policy,
                    "wall_s": result.wall_time_s,
                    "nit": result.nit,
                    "evaluations_s": totals["evaluations"],
                    "ipopt_own_s": totals["calls"] - totals["evaluations"],
                    "total_s": result.fun if result.success else float("nan"),
                }
                best = row if best is None or row["wall_s"] < best["wall_s"] else best
            rows.append(best)
    print(json.dumps(rows))


def _run_child(variant: str) -> list[dict]:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    command = [sys.executable, __file__, "--child", variant]
    output = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    return json.loads(output.stdout.strip().splitlines()[-1])


def _summary(rows: list[dict], base: list[dict], policy: str) -> str:
    parts = []
    for group in GROUPS:
        mine = [r for r in rows if r["group"] == group and r["policy"] == policy]
        theirs = [b for b in base if b["group"] == group and b["policy"] == policy]
        gap = max(abs(r["total_s"] / b["total_s"] - 1.0) for r, b in zip(mine, theirs, strict=True))

        def median(key, rows=mine):
            return np.median([r[key] for r in rows])

        parts.append(
            f"{group}: {median('wall_s') * 1e3:.0f} ms, {median('nit'):.0f} it "
            f"(evaluations {median('evaluations_s') * 1e3:.0f} ms, IPOPT's own "
            f"{median('ipopt_own_s') * 1e3:.0f} ms), totals {gap:.0e}"
        )
    return "\n    ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    parser.add_argument("--child", choices=VARIANTS, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.child)
        return
    sys.path.insert(0, str(Path(__file__).parent))
    from _timing import machine

    print(machine())
    results = {variant: _run_child(variant) for variant in args.variants}
    base = results.get("full", next(iter(results.values())))
    for policy in ("default", "scaled start"):
        for variant, rows in results.items():
            print(f"{policy}, {variant}:\n    {_summary(rows, base, policy)}", flush=True)


if __name__ == "__main__":
    main()
