"""The default starts' first round: one IPOPT per start, all starts in one NLP, FATROP.

Run: python benchmarks/bench_ipopt_structures.py [--repeats 3] [--fatrop-timeout 30]

Two ideas of issue 12 for the multi-start's cost, measured on the round every start
pays (the cold solve on the first slot layer; the exchange's later rounds are left out):

- **stacked**: the k default starts as k independent copies of the NLP in one IPOPT
  problem (block-diagonal, objective the sum of the copies' totals), so IPOPT's set-up
  and its per-iteration overhead are paid once instead of k times. The copies share one
  barrier parameter and one step length, so the iterations are those of the hardest
  copy or more. Printed: its wall time and iterations beside the k separate solves
  (shipped), and the largest relative difference of a copy's total from its own
  separate solve (the same local optimum, or not).
- **FATROP** (CasADi's structure-exploiting interior-point solver) on the NLP as one
  stage (no dynamics; N = 0 and N = 1), from the first start, in a child process
  stopped after ``--fatrop-timeout`` seconds.

Problems: the paper's four cases and two seeded random tasks of 4, 8 and 16 segments
(``bench_ipopt.random_task``); OpenBLAS on one thread as the tests and workers run it.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import casadi as ca
import numpy as np
from _timing import machine
from bench_ipopt import PAPER_CASES, random_task

from delta_ocp.problem import paper_problem
from delta_ocp.solvers.segment_nlp import solve as ipopt_loop
from delta_ocp.solvers.segment_nlp.build import IPOPT_OPTIONS


def _problems():
    problems = [(name, paper_problem(**kw)) for name, kw in PAPER_CASES.items()]
    for n in (4, 8, 16):
        problems += [(f"random {n} segments, task {seed}", random_task(n, seed)) for seed in (0, 1)]
    return problems


def first_round(problem, slot_correction: bool = True):
    """The 1-layer NLP and the inputs of the first round of every default start."""
    options = ipopt_loop.IpoptOptions(slot_correction=slot_correction)
    nlps = ipopt_loop._LayeredNLPs(problem, options)
    nlp = nlps(1)
    lbx, ubx = ipopt_loop._variable_bounds(problem, nlp)
    lbg, ubg = nlp.constraint_bounds(problem.limits, problem.geometry.joint_limits_rad, 1)
    starts = []
    for row in ipopt_loop._start_rows(problem, None, options):
        times = np.clip(row, *problem.time_bounds_s)
        x0 = nlp.pack_x(times, ipopt_loop._stacked_coefficients(problem, times))
        layer = ipopt_loop._slot_layer(problem, nlp, times, nlps.knots_on_range_end)
        starts.append((x0, nlp.pack_parameters(problem.knots_rad, [layer])))
    bounds = {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
    return nlp, starts, bounds


def separate(nlp, starts, bounds):
    """(wall s, iterations, totals): one cold IPOPT solve per start, as shipped."""
    begin, iterations, totals = time.perf_counter(), 0, []
    for x0, params in starts:
        solution = nlp.solver(x0=x0, p=params, **bounds)
        iterations += int(nlp.solver.stats()["iter_count"])
        totals.append(float(solution["f"]))
    return time.perf_counter() - begin, iterations, np.array(totals)


def stacked_solver(nlp, k: int):
    """One nlpsol over k copies of the NLP (returns (solver, build s))."""
    oracle = nlp.solver.oracle()
    xs = [ca.SX.sym(f"x{i}", oracle.size1_in(0)) for i in range(k)]
    ps = [ca.SX.sym(f"p{i}", oracle.size1_in(1)) for i in range(k)]
    objectives, rows = zip(*(oracle(x, p) for x, p in zip(xs, ps, strict=True)), strict=True)
    problem = {
        "x": ca.vertcat(*xs),
        "p": ca.vertcat(*ps),
        "f": sum(objectives),
        "g": ca.vertcat(*rows),
    }
    begin = time.perf_counter()
    solver = ca.nlpsol("stacked", "ipopt", problem, dict(IPOPT_OPTIONS))
    return solver, time.perf_counter() - begin


def stacked(solver, nlp, starts, bounds):
    """(wall s, iterations, totals per copy, status) of the stacked solve."""
    k = len(starts)
    tiled = {key: np.tile(value, k) for key, value in bounds.items()}
    begin = time.perf_counter()
    solution = solver(
        x0=np.concatenate([x0 for x0, _ in starts]),
        p=np.concatenate([params for _, params in starts]),
        **tiled,
    )
    wall = time.perf_counter() - begin
    x = np.asarray(solution["x"]).ravel().reshape(k, -1)
    stats = solver.stats()
    totals = x[:, : nlp.n_segments].sum(axis=1)
    return wall, int(stats["iter_count"]), totals, str(stats["return_status"])


def fatrop_child(index: int, stages: int) -> None:
    """Solve problem ``index``'s first start with FATROP on one stage; print one line."""
    warnings.simplefilter("ignore")
    _, problem = _problems()[index]
    nlp, starts, bounds = first_round(problem)
    oracle = nlp.solver.oracle()
    n_x, n_g = oracle.size1_in(0), oracle.size1_out(1)
    x, p = ca.SX.sym("x", n_x), ca.SX.sym("p", oracle.size1_in(1))
    f, g = oracle(x, p)
    layout = {"N": stages, "nx": [0] * (stages + 1), "nu": [n_x] + [0] * stages}
    layout["ng"] = [n_g] + [0] * stages
    options = {"structure_detection": "manual", **layout, "expand": True, "print_time": False}
    options["fatrop"] = {"print_level": 0, "tol": 1e-12, "max_iter": 300}
    solver = ca.nlpsol("fatrop_one_stage", "fatrop", {"x": x, "p": p, "f": f, "g": g}, options)
    x0, params = starts[0]
    begin = time.perf_counter()
    solution = solver(x0=x0, p=params, **bounds)
    wall = time.perf_counter() - begin
    print(
        f"{wall * 1e3:.1f} ms, status {solver.stats().get('return_status')}, "
        f"total {float(solution['f']):.10f}"
    )


def fatrop_line(index: int, stages: int, timeout_s: float) -> str:
    command = [sys.executable, __file__, "--fatrop-child", str(index), str(stages)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return f"no answer within {timeout_s:.0f} s (stopped)"
    lines = done.stdout.strip().splitlines()
    return lines[-1] if done.returncode == 0 and lines else f"failed: {done.stderr[-200:]}"


def _wall(result) -> float:
    return result[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--fatrop-timeout", type=float, default=30.0)
    parser.add_argument("--fatrop-child", nargs=2, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.fatrop_child:
        fatrop_child(*args.fatrop_child)
        return
    warnings.simplefilter("ignore")
    print(machine())
    print("first round of the default starts; wall = min over repeats")
    for name, problem in _problems():
        nlp, starts, bounds = first_round(problem)
        solver, build_s = stacked_solver(nlp, len(starts))
        runs = range(args.repeats)
        apart = min((separate(nlp, starts, bounds) for _ in runs), key=_wall)
        together = min((stacked(solver, nlp, starts, bounds) for _ in runs), key=_wall)
        moved = np.max(np.abs(together[2] / apart[2] - 1.0))
        print(
            f"{name:28s} k={len(starts)}  separate {apart[0] * 1e3:7.1f} ms {apart[1]:4d} it"
            f"  stacked {together[0] * 1e3:7.1f} ms {together[1]:4d} it ({together[3]},"
            f" build {build_s * 1e3:.0f} ms)  separate/stacked {apart[0] / together[0]:4.2f}"
            f"  copies' totals moved {moved:.1e}",
            flush=True,
        )
    for stages in (0, 1):
        line = fatrop_line(0, stages, args.fatrop_timeout)
        print(f"FATROP, one stage (N = {stages}), paper case, first start: {line}", flush=True)


if __name__ == "__main__":
    main()
