"""Where IPOPT's default multi-start spends its time, start by start, on long random tasks.

Run: python benchmarks/bench_ipopt_starts.py [--tasks 200] [--first 20000] [--jobs 2]

The tasks are those of ``bench_never_miss.py`` (the slow test's long random tasks,
4 to 16 segments, a time bound active). Each task runs the default policy's starts
one by one as ``solve_ipopt`` does (the same start rows and exchange loop), and each
IPOPT call's iteration count is recorded. Printed:

- per start kind (scaled, upper bounds, random 1-3): median iterations, the share of
  all start time, and how often the start ends on the task's best answer;
- the starts that ran into IPOPT's iteration cap (``ipopt.max_iter``, 300): how many,
  and their share of all start time (time that buys no answer: such a start ends
  uncertified unless an earlier round certified);
- for a smaller cap k: how many tasks' best answer came *only* from starts with a
  round of more than k iterations (a cap at k would change the answer there; 0 is
  the condition for a cap to be safe on these tasks), and the share of start time
  in starts with such a round (an upper bound on what the cap would save).

Iteration counts are deterministic (OpenBLAS on one thread), so the counts do not
depend on the machine's load; the time shares do a little.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before any BLAS loads; workers inherit

import numpy as np
from _timing import machine
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

CAPS = (60, 80, 100, 150, 200)
KINDS = ("scaled", "upper", "random 1", "random 2", "random 3")
#: A start "ends on the best" when its certified total is within this of the task's best.
SAME_ANSWER = 1e-9


def one_task(seed: int) -> list[dict]:
    """Run every default start of task ``seed``; one record per start."""
    import warnings

    import test_ipopt_random_tasks as tasks

    from delta_ocp.solvers.segment_nlp import solve as loop

    warnings.simplefilter("ignore", RuntimeWarning)
    problem = tasks.random_task(seed, tasks.long_degrees(seed), first_solve=tasks.SCALED_START_ONLY)
    options = loop.IpoptOptions(seed=seed)
    rounds: list[int] = []
    solve_round = loop._solve_round

    def counted(problem, nlp, state, bounds):
        before = state.iterations
        answer = solve_round(problem, nlp, state, bounds)
        rounds.append(state.iterations - before)
        return answer

    loop._solve_round = counted
    try:
        nlps = loop._LayeredNLPs(problem, options)
        records = []
        for kind, row in zip(KINDS, loop._start_rows(problem, None, options), strict=False):
            rounds.clear()
            begin = time.perf_counter()
            outcome = loop._run_start(problem, nlps, row, options)
            records.append(
                {
                    "seed": seed,
                    "kind": kind,
                    "wall_s": time.perf_counter() - begin,
                    "iterations": outcome.iterations,
                    "largest_round": max(rounds, default=0),
                    "capped": outcome.return_status == "Maximum_Iterations_Exceeded",
                    "total_s": outcome.best.total_s if outcome.certified else np.inf,
                }
            )
    finally:
        loop._solve_round = solve_round
    best = min(record["total_s"] for record in records)
    for record in records:
        record["on_best"] = bool(record["total_s"] <= best * (1.0 + SAME_ANSWER))
    return records


def _report(records: list[dict]) -> None:
    total_wall = sum(r["wall_s"] for r in records)
    tasks = sorted({r["seed"] for r in records})
    print(f"{len(tasks)} tasks, {len(records)} starts, {total_wall:.1f} s of start time")
    for kind in KINDS:
        mine = [r for r in records if r["kind"] == kind]
        if not mine:
            continue
        share = sum(r["wall_s"] for r in mine) / total_wall
        on_best = sum(r["on_best"] for r in mine)
        print(
            f"  {kind:9s} median {np.median([r['iterations'] for r in mine]):5.0f} it,"
            f" {share:6.1%} of the time, on the best answer in {on_best}/{len(mine)} tasks"
        )
    capped = [r for r in records if r["capped"]]
    capped_share = sum(r["wall_s"] for r in capped) / total_wall
    print(f"  starts that hit the 300-iteration cap: {len(capped)}, {capped_share:.1%} of the time")
    for cap in CAPS:
        over = [r for r in records if r["largest_round"] > cap]
        cut = [
            seed
            for seed in tasks
            if all(r["largest_round"] > cap for r in records if r["seed"] == seed and r["on_best"])
        ]
        share = sum(r["wall_s"] for r in over) / total_wall
        print(
            f"  cap {cap:3d}: {len(over):4d} starts have a longer round ({share:.1%} of the"
            f" time); tasks whose best only such starts reach: {len(cut)} {cut[:10]}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=200)
    parser.add_argument("--first", type=int, default=20_000)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    print(machine())
    seeds = range(args.first, args.first + args.tasks)
    records: list[dict] = []
    with ProcessPoolExecutor(args.jobs) as pool:
        for task_records in tqdm(pool.map(one_task, seeds), total=len(seeds), unit="task"):
            records += task_records
    _report(records)


if __name__ == "__main__":
    main()
