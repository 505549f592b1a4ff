"""The never-miss evidence on other robots, block by block, as the slow tests hold it.

Run: python benchmarks/never_miss_blocks.py

Prints a Markdown table: per block of 1,000 varied tasks of
``tests/test_never_miss_varied.py`` (``SLOW_BLOCKS``), the tasks IPOPT misses, those
the SQP misses, those both miss, and those ``sqp_ipopt`` misses at its default (both
solvers, the SQP with its segment probes, the lower answer kept), then the tasks that
once were misses and that later passes fixed. Nothing is solved here: the figures are
the test module's tables (imported, so they cannot drift apart), which the slow run
keeps true. Each known miss is a strict expected failure there, so a fixed one fails the
run until it leaves the table (``pytest -m slow tests/test_never_miss_varied.py -k
varied_tasks_1000`` judges every block; ``-k "varied_tasks_1000 and 44000"`` one). The
CPU-tied misses (tasks built on another CPU's rounding, ``CPU_TIED_MISSES``) and the
misses on one CPU only are listed apart.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

BLOCK = 1_000


def _seeds(table, solver: str) -> set[int]:
    return {seed for seed, name in table if name == solver}


def sqp_ipopt_misses(varied) -> set[int]:
    """Tasks both defaults miss on which the SQP's probes (the default's) leave a miss."""
    both = _seeds(varied.KNOWN_MISSES, "ipopt") & _seeds(varied.KNOWN_MISSES, "sqp")
    return {seed for seed in both if (seed, "sqp") in varied.PROBES_LEAVE}


def fixed_since(varied) -> dict[int, str]:
    """Tasks once missed that a later pass fixed, with the test that holds the fix."""
    fixed = {seed: "the SQP's restart (STALLED_RUNS)" for seed in varied.STALLED_RUNS}
    fixed |= {seed: "the SQP's repricing (REPRICED_RUNS)" for seed in varied.REPRICED_RUNS}
    fixed |= {seed: "the SQP's restoration (RESTORED_RUNS)" for seed in varied.RESTORED_RUNS}
    fixed |= {seed: "the SQP's fallback starts (FALLBACK_RUNS)" for seed in varied.FALLBACK_RUNS}
    fixed |= {
        seed: "IPOPT's fallback starts (IPOPT_FALLBACK_RUNS)"
        for seed, _, _ in varied.IPOPT_FALLBACK_RUNS
    }
    return fixed


def _cell(seeds: set[int]) -> str:
    return f"{len(seeds)}" + (f" ({', '.join(map(str, sorted(seeds)))})" if seeds else "")


def table(varied) -> list[str]:
    """The Markdown rows, a header and one per block, then the total."""
    ipopt = _seeds(varied.KNOWN_MISSES, "ipopt")
    sqp = _seeds(varied.KNOWN_MISSES, "sqp")
    combined = sqp_ipopt_misses(varied)
    fixed = fixed_since(varied)
    rows = [
        "| block | tasks | IPOPT misses | SQP misses | both | `sqp_ipopt` misses | fixed since |",
        "|---|---|---|---|---|---|---|",
    ]
    for first in varied.SLOW_BLOCKS:
        block = set(range(first, first + BLOCK))
        rows.append(
            f"| {first} | {BLOCK:,} | {_cell(ipopt & block)} | {_cell(sqp & block)} "
            f"| {_cell(ipopt & sqp & block)} | {_cell(combined & block)} "
            f"| {_cell(set(fixed) & block)} |"
        )
    n_tasks = BLOCK * len(varied.SLOW_BLOCKS)
    rows.append(
        f"| all | {n_tasks:,} | {len(ipopt)} | {len(sqp)} | {len(ipopt & sqp)} "
        f"| {len(combined)} | {len(fixed)} |"
    )
    return rows


def main() -> None:
    import test_never_miss_varied as varied

    print("\n".join(table(varied)))
    print("\nfixed since:")
    for seed, how in sorted(fixed_since(varied).items()):
        print(f"  {seed}: {how}")
    print("\nCPU-tied misses (the task as another CPU builds it, with the tie rule):")
    for (seed, solver), why in sorted(varied.CPU_TIED_MISSES.items()):
        print(f"  {seed} {solver}: {why}")
    print("known misses that are not misses on some CPUs:")
    for (seed, solver), cpus in sorted(varied.NOT_MISSED_ON.items()):
        print(f"  {seed} {solver}: not on {', '.join(sorted(cpus))}")
    print("the segment probes leave (segment_probes = true):")
    for (seed, solver), why in sorted(varied.PROBES_LEAVE.items()):
        print(f"  {seed} {solver}: {why}")


if __name__ == "__main__":
    main()
