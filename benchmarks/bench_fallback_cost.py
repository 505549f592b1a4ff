"""What IPOPT's fallback starts cost, and where they run: the default against none.

Run: python benchmarks/bench_fallback_cost.py [--tasks 700] [--first 10000] [--jobs 2]

The tasks are those of the slow test ``tests/test_ipopt_random_tasks.py``'s 2,000 random
tasks with active time bounds (imported from there): random reachable key points,
velocity and acceleration limits, bounds pulled onto the loose optimum, which leaves
many tasks infeasible. Each task is solved by the default ``solve_ipopt`` and by the
same call with ``n_fallback_starts=0``, alternated. The fallback starts run only where
no solved run certifies and the verdict is not INFEASIBLE, so the two answers differ
only on those tasks: the script prints how many there are, what the fallback made of
them (certified or not), their time ratio, and the whole run's time ratio.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _timing import machine
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def one_task(seed: int) -> dict:
    """Task ``seed`` solved with the default fallback and without it."""
    import warnings

    import test_ipopt_random_tasks as tasks

    from delta_ocp.solvers.segment_nlp.solve import solve_ipopt

    warnings.simplefilter("ignore", RuntimeWarning)
    problem = tasks.random_task(seed)
    row = {"seed": seed, "segments": problem.n_segments}
    for name, fallback in (("none", 0), ("default", None)):
        options = {} if fallback is None else {"n_fallback_starts": fallback}
        start = time.perf_counter()
        result = solve_ipopt(problem, seed=seed, **options)
        row[f"{name}_s"] = time.perf_counter() - start
        row[f"{name}_status"] = result.status.value
        row[f"{name}_fun"] = result.fun
        row[f"{name}_fallback"] = int(result.info.get("fallback_starts", 0))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tasks", type=int, default=700)
    parser.add_argument("--first", type=int, default=10_000, help="first task seed")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    if args.tasks < 1:
        parser.error(f"--tasks must be >= 1, got {args.tasks}")
    print(machine())
    seeds = range(args.first, args.first + args.tasks)
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(tqdm(pool.map(one_task, seeds, chunksize=2), total=len(seeds), unit="task"))
    statuses = dict(Counter(row["none_status"] for row in rows))
    print(f"{len(rows)} tasks ({seeds.start}..{seeds.stop - 1}); without the fallback: {statuses}")
    ran = [r for r in rows if r["default_fallback"]]
    rescued = [r for r in ran if r["default_status"] == "success" and r["none_status"] != "success"]
    print(
        f"the fallback starts ran on {len(ran)} tasks "
        f"({sum(r['none_status'] == 'not_certified' for r in ran)} not certified without them), "
        f"certified {len(rescued)} of them" + "".join(f"; task {r['seed']}" for r in rescued)
    )
    if ran:
        ratios = np.array([r["default_s"] / r["none_s"] for r in ran])
        print(
            f"  their time with / without: median {np.median(ratios):.2f}x, "
            f"min {ratios.min():.2f}x, max {ratios.max():.2f}x"
        )
    same = [r for r in rows if not r["default_fallback"]]
    moved = [r for r in same if r["default_fun"] != r["none_fun"]]
    print(f"tasks where it did not run: {len(same)}, answers that differ there: {len(moved)}")
    total = {name: sum(r[f"{name}_s"] for r in rows) for name in ("none", "default")}
    print(
        f"all solves: {total['default']:.1f} s with the fallback, {total['none']:.1f} s "
        f"without ({total['default'] / total['none']:.2f}x)"
    )


if __name__ == "__main__":
    main()
