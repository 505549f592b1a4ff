"""Does IPOPT's (or the SQP's) default ever miss? Count it on random tasks of 4 to 16 segments.

Run: python benchmarks/bench_never_miss.py [--tasks 1000] [--first 20000] [--jobs 2]
                                           [--solver ipopt|sqp]

The tasks and the reference are those of the slow test
``tests/test_ipopt_random_tasks.py::test_long_random_tasks_with_active_bounds_1000``
(imported from there, so the two cannot drift apart): task ``seed`` is a
4-3-...-3-4 gate path of ``4 + seed % 13`` segments with random reachable key points,
random velocity (and in half the tasks acceleration) limits, and time bounds pulled
onto the loose optimum so that a bound is active. The reference is a much more
expensive search: the improved PSO (20 x 200), then IPOPT from the PSO's answer,
4,096 scaled random shapes, the upper bounds and six random starts,
every candidate checked by the test's independent checker (numpy.polynomial roots,
none of the package's spline or peak code).

With ``--solver sqp`` the solver is the peak SQP and the reference that of
``tests/test_sqp_random_tasks.py``'s slow runs (the improved PSO, and the SQP from
the PSO's answer, the upper bounds, 20 random starts and 4,096 scaled shapes).

A miss is: the default's certified answer failing the independent check, the
default more than 1e-7 relative above the reference, or the default not certifying
a task the reference solves. The script prints the count, the tasks by outcome, the tasks
where the default added its fallback starts (``n_fallback_starts``), the
default's wall time by number of segments, and the worst gap.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _timing import machine
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

RELATIVE = 1e-7


def one_task(seed: int, solver: str = "ipopt") -> dict:
    """Solve task ``seed`` with the default and the reference; return what happened."""
    import warnings

    import test_ipopt_random_tasks as tasks
    import test_sqp_random_tasks as sqp_tasks

    from delta_ocp.solvers.registry import solve
    from delta_ocp.solvers.segment_nlp.solve import solve_ipopt

    warnings.simplefilter("ignore", RuntimeWarning)
    problem = tasks.random_task(seed, tasks.long_degrees(seed), first_solve=tasks.SCALED_START_ONLY)
    start = time.perf_counter()
    if solver == "sqp":
        result = solve(problem, "sqp", seed=seed)
    else:
        result = solve_ipopt(problem, seed=seed)
    wall = time.perf_counter() - start
    certified = bool(result.success and tasks._certified_independently(problem, result.x))
    candidates = [result.x] if result.success else []
    if solver == "sqp":
        reference = sqp_tasks.reference_total(problem, candidates, seed)
    else:
        reference = tasks.reference_total(problem, candidates, seed, tasks.LONG)
    gap = (result.fun - reference) / reference if certified and np.isfinite(reference) else np.nan
    miss = (result.success and not certified) or (
        np.isfinite(reference) and (not certified or gap > RELATIVE)
    )
    return {
        "seed": seed,
        "segments": problem.n_segments,
        "status": result.status.value,
        "wall_s": wall,
        "gap": gap,
        "reference_solved": bool(np.isfinite(reference)),
        "miss": bool(miss),
        "fallback_starts": int(result.info.get("fallback_starts", 0)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tasks", type=int, default=1000)
    parser.add_argument("--first", type=int, default=20_000, help="first task seed")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--solver", choices=("ipopt", "sqp"), default="ipopt")
    args = parser.parse_args()
    print(machine(), f"solver {args.solver}")
    seeds = range(args.first, args.first + args.tasks)
    start = time.perf_counter()
    task = functools.partial(one_task, solver=args.solver)
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(tqdm(pool.map(task, seeds, chunksize=4), total=len(seeds), unit="task"))
    elapsed = time.perf_counter() - start
    misses = [r for r in rows if r["miss"]]
    solved = [r for r in rows if r["reference_solved"]]
    print(
        f"{len(rows)} tasks ({args.first}..{args.first + args.tasks - 1}) in {elapsed:.0f} s: "
        f"{len(misses)} misses; reference solved {len(solved)}, default certified "
        f"{sum(r['status'] == 'success' for r in rows)}, default infeasible "
        f"{sum(r['status'] == 'infeasible' for r in rows)}"
    )
    fallback = [r for r in rows if r["fallback_starts"]]
    print(
        f"fallback starts added on {len(fallback)} tasks"
        + "".join(f"; task {r['seed']} ({r['status']}, {r['wall_s']:.2f} s)" for r in fallback)
    )
    for r in misses:
        where = f"task {r['seed']} ({r['segments']} segments)"
        print(f"  miss: {where} {r['status']}, gap {r['gap']:.2e}")
    gaps = np.array([r["gap"] for r in solved if np.isfinite(r["gap"])])
    if gaps.size:
        print(f"gap to the reference: max {gaps.max():.2e}, median {np.median(gaps):.2e}")
    print("default wall time by segments (certified tasks): median / max ms")
    for n in sorted({r["segments"] for r in rows}):
        walls = [r["wall_s"] for r in rows if r["segments"] == n and r["status"] == "success"]
        if walls:
            median, worst = np.median(walls) * 1e3, np.max(walls) * 1e3
            print(f"  n={n:2d}: {median:7.1f} / {worst:7.1f} ({len(walls)} tasks)")


if __name__ == "__main__":
    main()
