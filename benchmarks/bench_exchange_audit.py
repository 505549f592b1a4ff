"""Audit the never-miss reference: does IPOPT's first-order exchange find lower optima?

Run: python benchmarks/bench_exchange_audit.py [--first 30000] [--last 40000] [--step 5]
                                               [--jobs 2] [--no-judge]

The varied tasks of the slow test ``tests/test_never_miss_varied.py`` (imported from
there, so they cannot drift apart) are judged against a reference whose IPOPT searches
use the default exchange (slot rows corrected by a Newton step onto the peaks). On task
39127 IPOPT with the first-order exchange (``slot_correction = false``, the slot rows
fixed at the critical points of the previous round) certifies a point 3.8e-4 below that
reference from every default start: the paths of the two exchanges differ, and so can
the basins they end in. This script screens the tasks ``first, first + step, ...`` below
``last`` for more such cases: per task the default ``ipopt`` and ``sqp`` (the two judged
solvers) and ``ipopt`` with ``slot_correction = false``, all from their default starts
and the task's seed. It counts where the first-order answer is certified more than 1e-7
relative below both defaults' best (flagged), above it, within it, and where only one
side certifies. Each flagged task is then judged against the slow test's reference (the
PSO and the two expensive searches, ``_judged``; ``--no-judge`` skips it): whether the
first-order answer beats the reference the blocks were judged against and, where it
does, whether either default misses as the test judges a miss with it in the reference
(a point lower only by its use of the certificate's tolerance makes no miss).

Per-task figures are independent of ``--jobs`` (each task uses its own seed).
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _timing import machine
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

RELATIVE = 1e-7
FIRST_ORDER = {"slot_correction": False}


def one_task(seed: int) -> dict:
    """The three answers to varied task ``seed`` and their wall times."""
    import warnings

    import test_never_miss_varied as varied

    from delta_ocp.solvers.registry import solve

    warnings.simplefilter("ignore", RuntimeWarning)
    problem = varied.varied_task(seed)
    row = {"seed": seed, "segments": problem.n_segments}
    for name, solver, options in (
        ("ipopt", "ipopt", None),
        ("sqp", "sqp", None),
        ("first_order", "ipopt", FIRST_ORDER),
    ):
        start = time.perf_counter()
        result = solve(problem, solver, seed=seed, options=options)
        row[f"{name}_s"] = time.perf_counter() - start
        row[name] = result.fun if result.success else np.inf
        if name == "first_order":  # the flagged tasks' judgement takes it into the reference
            row["first_order_x"] = result.x
    return row


def classify(row: dict) -> str:
    """Where the first-order answer stands against the best of the two defaults."""
    best, first = min(row["ipopt"], row["sqp"]), row["first_order"]
    if not np.isfinite(first):
        return "defaults only" if np.isfinite(best) else "none certified"
    if not np.isfinite(best):
        return "first-order only"
    if first < best * (1.0 - RELATIVE):
        return "first-order lower"
    if first > best * (1.0 + RELATIVE):
        return "first-order higher"
    return "same"


def judge(seed: int, first_order_s: float, first_order_x) -> str:
    """The first-order answer against the slow test's reference of task ``seed``, and
    whether, with that answer among the reference's points, a default answer misses as
    the test judges a miss (above the reference, above the search held to the answer's
    own violation and above it with both on the floor): a lower total bought with the
    certificate's 1e-9 of tolerance is no miss (task 31820, ``TOLERANCE_BEATEN``)."""
    import test_never_miss_varied as varied

    judged = varied._judged(seed)
    reference = judged.reference
    if not np.isfinite(reference):
        return f"task {seed}: the reference certifies nothing, first-order {first_order_s!r}"
    gap = first_order_s / reference - 1.0
    verdict = "BEATS the reference" if gap < -RELATIVE else "does not beat the reference"
    line = f"task {seed}: first-order {first_order_s!r} {verdict} {reference!r} ({gap:+.2e})"
    if gap >= -RELATIVE:
        return line
    extra = [np.asarray(first_order_x)]
    for name, result in judged.results.items():
        if not result.success or result.fun <= first_order_s * (1.0 + RELATIVE):
            continue
        matched = judged.matched(result.x, extra)
        floor = judged.at_floor(result.x, extra)
        miss = result.fun > matched * (1.0 + RELATIVE) and (
            floor is None or floor[0] > floor[1] * (1.0 + RELATIVE)
        )
        at_floor = "none" if floor is None else f"{floor[0] / floor[1] - 1.0:+.2e}"
        line += (
            f"\n    {name} with it in the reference: {'MISS' if miss else 'hit'} "
            f"(matched {result.fun / matched - 1.0:+.2e}, at the floor {at_floor})"
        )
    return line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--first", type=int, default=30_000, help="first task seed")
    parser.add_argument("--last", type=int, default=40_000, help="seeds below this")
    parser.add_argument("--step", type=int, default=5, help="every step-th task")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--no-judge", action="store_true", help="skip the flagged tasks' reference")
    args = parser.parse_args()
    if args.step < 1 or args.last <= args.first:
        parser.error(
            f"need --step >= 1 and --last > --first, got {args.step}, {args.first}..{args.last}"
        )
    print(machine())
    seeds = range(args.first, args.last, args.step)
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(tqdm(pool.map(one_task, seeds, chunksize=2), total=len(seeds), unit="task"))
    print(
        f"{len(rows)} tasks ({args.first}..{args.last - 1}, step {args.step}) in "
        f"{time.perf_counter() - start:.0f} s"
    )
    kinds: dict[str, list[dict]] = {}
    for row in rows:
        kinds.setdefault(classify(row), []).append(row)
    for kind in (
        "same",
        "first-order lower",
        "first-order higher",
        "first-order only",
        "defaults only",
        "none certified",
    ):
        print(f"  {kind}: {len(kinds.get(kind, []))}")
    for row in kinds.get("first-order higher", []):
        best = min(row["ipopt"], row["sqp"])
        print(
            f"    higher: task {row['seed']} ({row['segments']} segments) "
            f"{row['first_order'] / best - 1.0:+.2e}"
        )
    flagged = kinds.get("first-order lower", []) + kinds.get("first-order only", [])
    for row in flagged:
        best = min(row["ipopt"], row["sqp"])
        gap = row["first_order"] / best - 1.0 if np.isfinite(best) else -np.inf
        print(
            f"    flagged: task {row['seed']} ({row['segments']} segments) {gap:+.2e} "
            "against the defaults' best"
        )
    walls = {
        name: np.array([r[f"{name}_s"] for r in rows]) for name in ("ipopt", "sqp", "first_order")
    }
    print(
        "wall time per task, median / max s: "
        + ", ".join(f"{name} {np.median(w):.2f} / {w.max():.2f}" for name, w in walls.items())
    )
    if flagged and not args.no_judge:
        print("flagged tasks against the slow test's reference:")
        for row in flagged:
            print("  " + judge(row["seed"], row["first_order"], row["first_order_x"]), flush=True)


if __name__ == "__main__":
    main()
