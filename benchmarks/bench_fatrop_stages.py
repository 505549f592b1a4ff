"""The segment-time NLP in stage order: FATROP against IPOPT on the first exchange round.

Run: python benchmarks/bench_fatrop_stages.py [--rows grid first-order corrected]
     [--timeout 20] [--repeats 3] [--problems 0 1 ...]

Issue 12 asks whether a structure-exploiting solver that CasADi ships (FATROP) pays.
FATROP needs an optimal-control layout: stages k = 0..N with states x_k and controls
u_k, each stage's rows depending on (x_k, u_k) only, and gap-closing rows
x_{k+1} - F(x_k, u_k) = 0. The shipped NLP couples all segments through one block of
spline conditions, so here it is rewritten, with the same limit and range rows:

- stage k < n: x_k = (q', q'') of every joint at key point k (physical units; none at
  k = 0, where the path starts at rest), u_k = (t_k, segment k's normalised
  coefficients C_k);
- the gap: x_{k+1} = (p_k'(1) / t_k, p_k''(1) / t_k^2), the end rates of segment k;
- the stage's equalities: C_k starts at key point k with the state's rates
  (c_0 = q_k, c_1 = q'_k t_k, 2 c_2 = q''_k t_k^2) and ends at key point k + 1;
- the stage's inequalities: the rows of ``segment_nlp.build.limit_rows`` (the shipped
  expressions) that depend on segment k;
- the last stage: x_n = 0 (the path ends at rest).

This is the same NLP (the same feasible times, the same optimum), in 4n + 2 conditions
per joint as before. Every start of the default policy (scaled, upper bounds, three
random) is solved once on the first round's rows: ``grid`` (the fixed grid only),
``first-order`` (plus one layer of slots at the start's critical points) or
``corrected`` (the slot rows following the peak, as shipped), by IPOPT with the
shipped options on the stage NLP, by FATROP (tol 1e-12) on the same NLP and, for
the slot variants, by the shipped IPOPT NLP of that round as the reference. FATROP can
hang inside its linear solver, so every solver runs in a child process and a start
without an answer within ``--timeout`` seconds is reported as such and skipped.

Printed per problem and start: each solver's wall time (min over the repeats),
iterations, total and its largest row violation (the NLP's rows, not the certificate);
then per row variant the FATROP runs without an answer and the median IPOPT/FATROP
ratio of the starts both answered. OpenBLAS on one thread, as the workers run it.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import subprocess
import sys
import threading
import time
import warnings
from dataclasses import dataclass

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import casadi as ca
import numpy as np
from _timing import machine
from bench_ipopt_structures import _problems, first_round

from delta_ocp.solvers.segment_nlp import solve as ipopt_loop
from delta_ocp.solvers.segment_nlp.build import (
    ANGLE_ORDER,
    DEFAULT_GRID_INTERVALS,
    IPOPT_OPTIONS,
    limit_rows,
)
from delta_ocp.trajectory.spline_system import spline_structure

ROW_VARIANTS = ("grid", "first-order", "corrected")
SOLVERS = ("shipped", "ipopt", "fatrop")
FATROP_OPTIONS = {"print_level": 0, "tol": 1e-12, "max_iter": 300}


@dataclass(frozen=True)
class StageNLP:
    """The NLP in stage order and how its vectors map to the shipped one.

    nlp : dict for ``nlpsol`` (x, p, f, g); p is the shipped parameter vector (knots,
        then the slot layers in use)
    layout : dict, FATROP's manual structure (N, nx, nu, ng)
    row_source : ndarray of int (m,), the shipped row of each stage row (-1: an
        equality of the stage layout, bounds 0)
    time_index : ndarray of int (n,), where t_k sits in x
    """

    nlp: dict
    layout: dict
    row_source: np.ndarray
    time_index: np.ndarray


def _end_rates(coeffs, time):
    """(q'(1), q''(1)) of a normalised segment in physical units, ((2 J,) SX)."""
    powers = np.arange(coeffs.shape[0], dtype=float)
    velocity = ca.mtimes(ca.DM(powers[None, :]), coeffs).T / time
    acceleration = ca.mtimes(ca.DM((powers * (powers - 1.0))[None, :]), coeffs).T / time**2
    return ca.vertcat(velocity, acceleration)


def _segment_of_rows(rows, times, coeffs) -> np.ndarray:
    """For each row, the segment whose variables it depends on."""
    segment = np.full(rows.numel(), -1)
    for k, (duration, block) in enumerate(zip(times, coeffs, strict=True)):
        depends = ca.which_depends(rows, ca.vertcat(duration, ca.vec(block)), 1, True)
        segment[np.array(depends, dtype=bool)] = k
    if np.any(segment < 0):
        raise RuntimeError("a row depends on no segment")
    return segment


def build_stage_nlp(problem, rows: str) -> StageNLP:
    """The stage-ordered NLP of ``problem`` with the first round's ``rows``."""
    structure = spline_structure(problem.degrees)
    degrees, n = structure.degrees, structure.n_segments
    joints = problem.knots_rad.shape[1]
    layers = 0 if rows == "grid" else 1
    knots = ca.SX.sym("knots_rad", n + 1, joints)
    states = [ca.SX.zeros(2 * joints)] + [ca.SX.sym(f"x{k}", 2 * joints) for k in range(1, n + 1)]
    times = [ca.SX.sym(f"t{k}") for k in range(n)]
    coeffs = [ca.SX.sym(f"c{k}", d + 1, joints) for k, d in enumerate(degrees)]
    row_orders = (ANGLE_ORDER, *problem.limits.active_orders)
    grid = np.linspace(0.0, 1.0, DEFAULT_GRID_INTERVALS + 1)
    shipped_rows, slot_symbols, _ = limit_rows(
        structure,
        ca.vertcat(*times),
        ca.vertcat(*coeffs),
        row_orders,
        grid,
        layers,
        rows == "corrected",
    )
    limit = ca.vertcat(*shipped_rows.expressions)
    segment = _segment_of_rows(limit, times, coeffs)
    w, g, source, ng = [], [], [], []
    for k in range(n):
        c, t = coeffs[k], times[k]
        velocity, acceleration = states[k][:joints], states[k][joints:]
        w += ([states[k]] if k else []) + [t, ca.vec(c)]
        g.append(states[k + 1] - _end_rates(c, t))
        equalities = ca.vertcat(
            c[0, :].T - knots[k, :].T,
            c[1, :].T - velocity * t,
            2.0 * c[2, :].T - acceleration * t**2,
            ca.sum1(c).T - knots[k + 1, :].T,
        )
        own = np.flatnonzero(segment == k)
        g += [equalities, limit[own.tolist()]]
        source += [-1] * (6 * joints) + own.tolist()
        ng.append(4 * joints + own.size)
    w.append(states[n])
    g.append(states[n])
    source += [-1] * (2 * joints)
    ng.append(2 * joints)
    parameters = ca.vertcat(ca.vec(knots), *(s for layer in slot_symbols for s in layer))
    nlp = {
        "x": ca.vertcat(*w),
        "p": parameters,
        "f": ca.sum1(ca.vertcat(*times)),
        "g": ca.vertcat(*g),
    }
    nu = [1 + (d + 1) * joints for d in degrees] + [0]
    layout = {"N": n, "nx": [0] + [2 * joints] * n, "nu": nu, "ng": ng}
    offsets = np.cumsum([0] + [a + b for a, b in zip(layout["nx"], nu, strict=True)])
    time_index = offsets[:n] + np.array(layout["nx"][:n])
    return StageNLP(nlp, layout, np.array(source), time_index)


def stage_point(problem, times: np.ndarray) -> np.ndarray:
    """The stage NLP's x for the spline of ``times`` (rates at the key points)."""
    structure = spline_structure(problem.degrees)
    padded = ipopt_loop._padded_coefficients(problem, times)
    parts = []
    for k, degree in enumerate(structure.degrees):
        c = padded[k, : degree + 1]
        rates = [c[1] / times[k], 2.0 * c[2] / times[k] ** 2] if k else []
        parts += [*rates, [times[k]], c.ravel(order="F")]
    parts.append(np.zeros(2 * problem.knots_rad.shape[1]))
    return np.concatenate(parts)


def stage_bounds(problem, stage: StageNLP, shipped, shipped_bounds: dict) -> dict:
    """lbx, ubx, lbg, ubg of the stage NLP from the shipped NLP's row bounds."""
    rows = stage.row_source
    mapped = shipped.n_equalities + np.maximum(rows, 0)
    lbg = np.where(rows >= 0, shipped_bounds["lbg"][mapped], 0.0)
    ubg = np.where(rows >= 0, shipped_bounds["ubg"][mapped], 0.0)
    size = stage.nlp["x"].numel()
    lbx, ubx = np.full(size, -np.inf), np.full(size, np.inf)
    lbx[stage.time_index], ubx[stage.time_index] = problem.lower_bounds_s, problem.upper_bounds_s
    return {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}


def _row_violation(solution, bounds) -> float:
    g = np.asarray(solution["g"], dtype=float).ravel()
    return float(np.max(np.maximum(bounds["lbg"] - g, g - bounds["ubg"]), initial=0.0))


def _solver(name: str, stage: StageNLP, shipped):
    if name == "shipped":
        return shipped.solver
    if name == "ipopt":
        return ca.nlpsol("stage_ipopt", "ipopt", stage.nlp, dict(IPOPT_OPTIONS))
    options = {"expand": True, "print_time": False, "structure_detection": "manual"}
    return ca.nlpsol(
        "stage_fatrop", "fatrop", stage.nlp, {**options, **stage.layout, "fatrop": FATROP_OPTIONS}
    )


def child(index: int, rows: str, name: str, first: int, repeats: int) -> None:
    """Solve starts ``first``, ... of problem ``index``; print one JSON line per start."""
    warnings.simplefilter("ignore")
    problem = _problems()[index][1]
    shipped, starts, shipped_bounds = first_round(problem, slot_correction=rows == "corrected")
    stage = build_stage_nlp(problem, rows)
    solver = _solver(name, stage, shipped)
    bounds = stage_bounds(problem, stage, shipped, shipped_bounds)
    for i, (shipped_x0, shipped_params) in enumerate(starts[first:], start=first):
        if name == "shipped":
            x0, params, these = shipped_x0, shipped_params, shipped_bounds
        else:  # the same start and slots; the grid rows take no slot parameters
            times = shipped.unpack_times(shipped_x0)
            x0, these = stage_point(problem, times), bounds
            params = shipped_params[: stage.nlp["p"].numel()]
        walls = []
        for _ in range(repeats):
            begin = time.perf_counter()
            solution = solver(x0=x0, p=params, **these)
            walls.append(time.perf_counter() - begin)
        stats = solver.stats()
        x = np.asarray(solution["x"], dtype=float).ravel()
        total = float(np.sum(x[: problem.n_segments] if name == "shipped" else x[stage.time_index]))
        line = {
            "start": i,
            "ms": min(walls) * 1e3,
            "it": int(stats.get("iter_count", -1)),
            "total": total,
            "status": str(stats.get("return_status")),
            "violation": _row_violation(solution, these),
        }
        print(json.dumps(line), flush=True)


def _reader(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


def run_solver(index: int, rows: str, name: str, n_starts: int, timeout_s: float, repeats: int):
    """{start: result dict or None (no answer within the timeout)} from child processes."""
    results, first = {}, 0
    while first < n_starts:
        task = [str(index), rows, name, str(first), str(repeats)]
        command = [sys.executable, __file__, "--child", *task]
        process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
        )
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=_reader, args=(process.stdout, lines), daemon=True).start()
        # The child builds first, so its first answer gets the build's time on top.
        deadline = timeout_s + 30.0
        while first < n_starts:
            try:
                line = lines.get(timeout=deadline)
            except queue.Empty:
                results[first] = None
                first += 1
                process.kill()
                break
            if line is None:
                first = n_starts if process.wait() == 0 else first + 1
                break
            if line.startswith("{"):
                answer = json.loads(line)
                results[answer["start"]] = answer
                first = answer["start"] + 1
                deadline = timeout_s
        process.wait()
    return results


def _cell(result) -> str:
    if result is None:
        return "no answer (stopped)"
    return (
        f"{result['ms']:7.1f} ms {result['it']:3d} it {result['total']:.10f}"
        f" (rows {result['violation']:.0e}, {result['status']})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="+", choices=ROW_VARIANTS, default=list(ROW_VARIANTS))
    parser.add_argument("--timeout", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--problems", nargs="+", type=int)
    parser.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        index, rows, name, first, repeats = args.child
        child(int(index), rows, name, int(first), int(repeats))
        return
    warnings.simplefilter("ignore")
    print(machine())
    print(f"first round of every default start; wall = min of {args.repeats}")
    print(f"FATROP options {FATROP_OPTIONS}")
    problems = _problems()
    chosen = args.problems if args.problems is not None else range(len(problems))
    for rows in args.rows:
        names = [s for s in SOLVERS if rows != "grid" or s != "shipped"]
        stopped, ratios, gaps = 0, [], []
        for index in chosen:
            label, problem = problems[index]
            n_starts = ipopt_loop._start_rows(problem, None, ipopt_loop.IpoptOptions()).shape[0]
            by_solver = {
                name: run_solver(index, rows, name, n_starts, args.timeout, args.repeats)
                for name in names
            }
            print(f"{rows} rows, {label}:", flush=True)
            for i in range(n_starts):
                cells = "  |  ".join(f"{name} {_cell(by_solver[name].get(i))}" for name in names)
                print(f"  start {i}: {cells}", flush=True)
                ipopt, fatrop = by_solver["ipopt"].get(i), by_solver["fatrop"].get(i)
                if fatrop is None:
                    stopped += 1
                elif ipopt is not None:
                    ratios.append(ipopt["ms"] / fatrop["ms"])
                    gaps.append(fatrop["total"] / ipopt["total"] - 1.0)
        print(
            f"{rows} rows: FATROP gave no answer on {stopped} starts; where both answered "
            f"({len(ratios)}), IPOPT/FATROP time median {np.median(ratios):.2f} "
            f"(min {np.min(ratios):.2f}, max {np.max(ratios):.2f}), FATROP's total relative "
            f"to IPOPT's from {np.min(gaps):.1e} to {np.max(gaps):.1e}",
            flush=True,
        )


if __name__ == "__main__":
    main()
