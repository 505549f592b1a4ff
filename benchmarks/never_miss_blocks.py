"""The never-miss evidence on other robots, block by block, as the slow tests hold it.

Run: python benchmarks/never_miss_blocks.py

Prints a Markdown table: per block of 1,000 varied tasks of
``tests/test_never_miss_varied.py`` (``SLOW_BLOCKS``), the tasks IPOPT misses, those
the SQP misses, those both miss, and those ``sqp_ipopt`` misses at its default (both
solvers, the SQP with its segment probes, the lower answer kept), then the tasks that
once were misses and that later passes fixed, and where another CPU's outcomes differ
from those of the CPU that judged the block. Nothing is solved here: the figures are
the test module's tables (imported, so they cannot drift apart), which the slow run
keeps true. Each known miss is a strict expected failure there, so a fixed one fails the
run until it leaves the table (``pytest -m slow tests/test_never_miss_varied.py -k
varied_tasks_1000`` judges every block; ``-k "varied_tasks_1000 and 44000"`` one).
The counts are the outcomes on the CPU that judged each block; the last column
gives another CPU's differences: the known misses it reaches (``NOT_MISSED_ON``), the
misses on it alone (``MISSED_ONLY_ON``, not counted in the block's columns) and the
seeds it builds into another task (``BUILT_OTHERWISE_ON``), and the CPU-tied misses
(``CPU_TIED_MISSES``, not counted either).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

BLOCK = 1_000
#: The CPUs of ``test_never_miss_varied`` by the names the table gives them.
CPU_NAMES = {"ZEN3": "Zen 3", "ZEN5": "Zen 5"}
SOLVER_NAMES = {"ipopt": "IPOPT", "sqp": "SQP"}
#: The last column's name for the CPU-tied misses: tasks as another CPU than the block's
#: built them, which the tie rule builds on every CPU (``CPU_TIED_MISSES``).
TIE_RULE = "as the tie rule builds it"


def _seeds(table, solver: str) -> set[int]:
    return {seed for seed, name in table if name == solver}


def block_misses(varied) -> set[tuple[int, str]]:
    """The known misses on the CPU that judged each block (a miss on another CPU only is
    not one of its block's)."""
    return {key for key in varied.KNOWN_MISSES if key not in varied.MISSED_ONLY_ON}


def sqp_ipopt_misses(varied) -> set[int]:
    """Tasks both defaults miss on which the SQP's probes (the default's) leave a miss."""
    misses = block_misses(varied)
    both = _seeds(misses, "ipopt") & _seeds(misses, "sqp")
    return {seed for seed in both if (seed, "sqp") in varied.PROBES_LEAVE}


def _cpu_name(varied, cpu: str) -> str:
    names = {getattr(varied, attribute): name for attribute, name in CPU_NAMES.items()}
    return names.get(cpu, cpu)


def other_cpus(varied, seeds) -> dict[str, dict[str, list[str]]]:
    """Per CPU, per kind of difference (reached, missed, built otherwise), the known-miss
    entries among ``seeds`` whose outcome there differs from the block's CPU's."""
    kinds: dict[str, dict[str, list[str]]] = {}

    def add(cpus, kind: str, entry: str) -> None:
        for cpu in sorted(cpus):
            kinds.setdefault(_cpu_name(varied, cpu), {}).setdefault(kind, []).append(entry)

    for table, kind in ((varied.NOT_MISSED_ON, "reached"), (varied.MISSED_ONLY_ON, "missed")):
        for (seed, solver), cpus in sorted(table.items()):
            if seed in seeds:
                add(cpus, kind, f"{seed} {SOLVER_NAMES[solver]}")
    for seed, cpus in sorted(varied.BUILT_OTHERWISE_ON.items()):
        if seed in seeds:
            add(cpus, "built otherwise", f"{seed}")
    for seed, solver in sorted(varied.CPU_TIED_MISSES):  # the task as another CPU built it
        if seed in seeds:
            add([TIE_RULE], "missed", f"{seed} {SOLVER_NAMES[solver]}")
    return kinds


def _other_cpus_cell(kinds: dict[str, dict[str, list[str]]], count_only: bool = False) -> str:
    parts = []
    for cpu, by_kind in sorted(kinds.items()):
        listed = [
            f"{kind} {len(entries) if count_only else ', '.join(entries)}"
            for kind, entries in by_kind.items()
        ]
        parts.append(f"{cpu}: {'; '.join(listed)}")
    return "; ".join(parts) or "-"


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
    misses = block_misses(varied)
    ipopt = _seeds(misses, "ipopt")
    sqp = _seeds(misses, "sqp")
    combined = sqp_ipopt_misses(varied)
    fixed = fixed_since(varied)
    rows = [
        "| block | tasks | IPOPT misses | SQP misses | both | `sqp_ipopt` misses | fixed since "
        "| on another CPU |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for first in varied.SLOW_BLOCKS:
        block = set(range(first, first + BLOCK))
        rows.append(
            f"| {first} | {BLOCK:,} | {_cell(ipopt & block)} | {_cell(sqp & block)} "
            f"| {_cell(ipopt & sqp & block)} | {_cell(combined & block)} "
            f"| {_cell(set(fixed) & block)} | {_other_cpus_cell(other_cpus(varied, block))} |"
        )
    n_tasks = BLOCK * len(varied.SLOW_BLOCKS)
    every_task = {seed for first in varied.SLOW_BLOCKS for seed in range(first, first + BLOCK)}
    rows.append(
        f"| all | {n_tasks:,} | {len(ipopt)} | {len(sqp)} | {len(ipopt & sqp)} "
        f"| {len(combined)} | {len(fixed)} "
        f"| {_other_cpus_cell(other_cpus(varied, every_task), True)} |"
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
        print(f"  {seed} {solver}: not on {', '.join(_cpu_name(varied, c) for c in sorted(cpus))}")
    print("misses on some CPUs only (not counted in their block's row):")
    for (seed, solver), cpus in sorted(varied.MISSED_ONLY_ON.items()):
        where = ", ".join(_cpu_name(varied, c) for c in sorted(cpus))
        print(f"  {seed} {solver}: on {where}: {varied.KNOWN_MISSES[seed, solver]}")
    print("seeds some CPUs build into another task (tested there with the tie rule):")
    for seed, cpus in sorted(varied.BUILT_OTHERWISE_ON.items()):
        print(f"  {seed}: on {', '.join(_cpu_name(varied, c) for c in sorted(cpus))}")
    print("the segment probes leave (segment_probes = true):")
    for (seed, solver), why in sorted(varied.PROBES_LEAVE.items()):
        print(f"  {seed} {solver}: {why}")


if __name__ == "__main__":
    main()
