"""The peak SQP against IPOPT, side by side, by number of segments.

Run: python benchmarks/bench_sqp.py [--repeats 5] [--segments 4 6 8 12 16] [--tasks 2]
                                    [--cold] [--instructions] [--both]

Both solvers run their default policy from the same five starts (the cheapest of 256
exactly scaled shapes, the upper bounds, three seeded random points) to a point the
exact checker certifies. For each problem (the paper's four cases, then seeded random
tasks per segment count, those of ``bench_ipopt.py``) the two are alternated
``--repeats`` times after one warm-up solve each (IPOPT's NLP build is in its warm-up,
and is printed apart); the lines give both medians and minima, the ratio of the
medians, both certified totals and their relative difference, and the SQP's iterations
per start. The summary takes the median per segment count. ``--cold`` also times a
first solve in a fresh process for each (imports and IPOPT's build included).
``--both`` alternates ``sqp_ipopt`` (both solvers from the same starts, the lower
certified answer kept) with them: its median, its ratio to IPOPT's and its total
against IPOPT's.

``--instructions`` (needs valgrind) counts the SQP's instructions per warm solve under
callgrind, for every problem: a process making one warm-up solve and then three more,
less one making the warm-up only, over three. Counts do not depend on the machine's
load, so two versions of the code compare by them on a busy machine (run the script in
each checkout); they are not times (the instructions per second of a workload vary).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
import warnings

import numpy as np
from _timing import machine
from bench_cli_startup import instructions
from bench_ipopt import PAPER_CASES, random_task

from delta_ocp.problem import paper_problem
from delta_ocp.solvers.registry import solve

SOLVERS = ("ipopt", "sqp")

COLD_SCRIPT = """
import time
start = time.perf_counter()
from delta_ocp.problem import paper_problem
from delta_ocp.solvers.registry import solve
result = solve(paper_problem(time_bounds_s=(0.01, 0.1)), {solver!r}, seed=0)
print(time.perf_counter() - start, result.fun)
"""


#: The problems of the instruction counts, built in the counted process as in main().
COUNT_SCRIPT = """
import sys, warnings
warnings.simplefilter("ignore", RuntimeWarning)
sys.path.insert(0, {bench!r})
from bench_ipopt import PAPER_CASES, random_task
from delta_ocp.problem import paper_problem
from delta_ocp.solvers.registry import solve
spec = {spec!r}
problem = paper_problem(**PAPER_CASES[spec]) if isinstance(spec, str) else random_task(*spec)
for _ in range(1 + {solves}):
    solve(problem, "sqp", seed=0)
"""
COUNTED_SOLVES = 3


def _solve_instructions(spec) -> float:
    """Instructions of one warm SQP solve of problem ``spec`` (a paper case or (n, seed))."""
    bench = os.path.dirname(os.path.abspath(__file__))
    counts = [
        instructions([sys.executable, "-c", COUNT_SCRIPT.format(bench=bench, spec=spec, solves=k)])
        for k in (0, COUNTED_SOLVES)
    ]
    return (counts[1] - counts[0]) / COUNTED_SOLVES


def print_instruction_counts(specs) -> None:
    print("\nSQP instructions per warm solve (callgrind):")
    by_segments = {}
    for label, spec, n in specs:
        count = _solve_instructions(spec)
        by_segments.setdefault(n, []).append(count)
        print(f"  {label:30s} n={n:2d}  {count / 1e6:8.1f} M")
    for n, counts in sorted(by_segments.items()):
        print(f"  {n:2d} segments: median {np.median(counts) / 1e6:.1f} M")


def measure(label: str, problem, repeats: int, solvers=SOLVERS) -> dict:
    """Alternate the solvers; print one line; return medians and totals."""
    first = {}
    for solver in solvers:  # warm-up: IPOPT builds its NLPs here, the SQP imports SciPy
        start = time.perf_counter()
        solve(problem, solver, seed=0)
        first[solver] = time.perf_counter() - start
    walls = {solver: [] for solver in solvers}
    results = {}
    for _ in range(repeats):
        for solver in solvers:
            start = time.perf_counter()
            results[solver] = solve(problem, solver, seed=0)
            walls[solver].append(time.perf_counter() - start)
    med = {s: float(np.median(walls[s])) for s in solvers}
    ipopt, sqp = results["ipopt"], results["sqp"]
    gap = (sqp.fun - ipopt.fun) / ipopt.fun if ipopt.success and sqp.success else np.nan
    print(
        f"{label:30s} n={problem.n_segments:2d}  IPOPT {med['ipopt'] * 1e3:7.1f} ms "
        f"(min {min(walls['ipopt']) * 1e3:6.1f}, first {first['ipopt'] * 1e3:6.0f})  "
        f"SQP {med['sqp'] * 1e3:6.1f} ms (min {min(walls['sqp']) * 1e3:6.1f})  "
        f"x{med['ipopt'] / med['sqp']:5.1f}  totals {ipopt.fun:.10f} / {sqp.fun:.10f} "
        f"({ipopt.status.value}/{sqp.status.value}, SQP - IPOPT {gap:+.1e})  "
        f"SQP iterations {sqp.info['iterations']}" + _both_line(results, med),
        flush=True,
    )
    return {"n": problem.n_segments, **med, "gap": gap}


def _both_line(results: dict, med: dict) -> str:
    if "sqp_ipopt" not in results:
        return ""
    both, ipopt = results["sqp_ipopt"], results["ipopt"]
    gap = (both.fun - ipopt.fun) / ipopt.fun if ipopt.success and both.success else np.nan
    return (
        f"  both {med['sqp_ipopt'] * 1e3:7.1f} ms (x{med['sqp_ipopt'] / med['ipopt']:4.2f} "
        f"of IPOPT), {both.info.get('chosen')} kept, both - IPOPT {gap:+.1e}"
    )


def cold_first_solve(solver: str) -> float:
    """Wall time of a first solve in a fresh interpreter (imports, builds), s."""
    script = COLD_SCRIPT.format(solver=solver)
    output = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    ).stdout
    return float(output.split()[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--segments", type=int, nargs="+", default=[4, 6, 8, 12, 16])
    parser.add_argument("--tasks", type=int, default=2, help="random tasks per segment count")
    parser.add_argument("--cold", action="store_true", help="also time a fresh process")
    parser.add_argument(
        "--instructions", action="store_true", help="also count the SQP under callgrind"
    )
    parser.add_argument("--both", action="store_true", help="also time solver sqp_ipopt")
    args = parser.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)
    print(machine())
    solvers = (*SOLVERS, "sqp_ipopt") if args.both else SOLVERS
    rows = [
        measure(name, paper_problem(**kwargs), args.repeats, solvers)
        for name, kwargs in PAPER_CASES.items()
    ]
    for n in args.segments:
        for seed in range(args.tasks):
            task = random_task(n, seed)
            rows.append(measure(f"random task {seed}", task, args.repeats, solvers))
    print("\nmedian over the problems of each segment count (ms):")
    for n in sorted({row["n"] for row in rows}):
        group = [row for row in rows if row["n"] == n]
        ipopt = np.median([row["ipopt"] for row in group]) * 1e3
        sqp = np.median([row["sqp"] for row in group]) * 1e3
        worst = np.nanmax([row["gap"] for row in group])
        both = np.median([row["sqp_ipopt"] for row in group]) * 1e3 if args.both else np.nan
        print(
            f"  {n:2d} segments ({len(group)} problems): IPOPT {ipopt:7.1f}  SQP {sqp:6.1f}  "
            f"ratio {ipopt / sqp:5.1f}  largest (SQP - IPOPT) / IPOPT {worst:+.1e}"
            + (f"  both {both:7.1f} (x{both / ipopt:4.2f} of IPOPT)" if args.both else "")
        )
    if args.cold:
        print("\nfirst solve in a fresh process (paper, t >= 0.01 s; imports and builds included):")
        for solver in SOLVERS:
            print(f"  {solver}: {cold_first_solve(solver) * 1e3:.0f} ms")
    if args.instructions:
        if shutil.which("valgrind") is None:
            print("--instructions: valgrind not found (apt-get install valgrind)")
            return
        specs = [(name, name, 4) for name in PAPER_CASES]
        tasks = [(n, seed) for n in args.segments for seed in range(args.tasks)]
        specs += [(f"random task {seed}", (n, seed), n) for n, seed in tasks]
        print_instruction_counts(specs)


if __name__ == "__main__":
    main()
