"""Wall time of the default run (`delta-ocp run`: paper config, all solvers and plots) by section.

Target on the 2-core reference machine: <= 10 s with ``--jobs 2`` (issue 12). Usage::

    python benchmarks/bench_default_run.py [--jobs N] [--config NAME_OR_PATH] [--keep DIR]

Runs the CLI in a fresh process (so imports, pool start-up and CasADi builds are
counted) into a temporary folder and prints its wall time by section:

- start-up: interpreter, imports and config parsing (the process's wall time minus
  the run's own, ``meta.json`` ``wall_time_s``);
- the run's steps as ``run_experiment`` timed them (``meta.json`` ``phases_s``:
  prepare, runs, store, plots, tables);
- inside ``runs`` (the workers' CPU-seconds, from the rows' ``wall_time_s``): the
  PSO rows (each its share of a joint run of its seeds), the IPOPT rows and, measured
  apart in a fresh process, the IPOPT builds every worker pays once per case's shape
  (first solve minus a second one); what remains of ``jobs x runs`` is pool start-up,
  pickling and the journal's appends;
- the journal's cost: the run's rows appended again into a fresh store, with the
  store's batched fsync and with one fsync per row, side by side; and its final rewrite.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from _timing import machine

BUILD_PROBE = """
import json, sys, time
from experiments.cli import resolve_config
from delta_ocp.solvers.registry import solve
config, _ = resolve_config(sys.argv[1] if len(sys.argv) > 1 else None)
ipopt = [s for s in config.solvers if s.solver == "ipopt"]
first = second = 0.0
for case in config.cases if ipopt else []:
    problem = config.problem(case)
    for attempt in range(2):
        start = time.perf_counter()
        solve(problem, "ipopt", seed=0, options=ipopt[0].options)
        elapsed = time.perf_counter() - start
        if attempt == 0:
            first += elapsed
        else:
            second += elapsed
print(json.dumps({"first_s": first, "second_s": second}))
"""


def _family(solver: str) -> str:
    if "pso" in solver:
        return "PSO"
    if "ipopt" in solver:
        return "IPOPT"
    if solver == "sqp":
        return "SQP"
    return "other"


def _solver_seconds(out: Path) -> tuple[dict, dict]:
    seconds, counts = defaultdict(float), defaultdict(int)
    with open(out / "runs.csv", newline="") as handle:
        for row in csv.DictReader(handle):
            family = _family(row["solver"])
            seconds[family] += float(row["wall_time_s"] or 0.0)
            counts[family] += 1
    return seconds, counts


def _build_seconds(config: str | None) -> float:
    """Per worker: first IPOPT solve of every case minus a second one (the builds)."""
    command = [sys.executable, "-c", BUILD_PROBE, *([config] if config else [])]
    probe = json.loads(subprocess.run(command, capture_output=True, text=True, check=True).stdout)
    return max(probe["first_s"] - probe["second_s"], 0.0)


def _journal_cost(out: Path) -> dict[str, float]:
    """Append the run's rows again into fresh stores: batched fsync against one per row."""
    from experiments.store import HISTORIES_FILE, RunStore, read_histories, read_runs

    header, rows = read_runs(out / "runs.csv")
    histories = read_histories(out / HISTORIES_FILE)
    records = [((r["case"], r["solver"], int(r["seed"])), r) for r in rows]
    costs = {}
    for label, every in (("batched fsync", None), ("fsync per row", 1)):
        with tempfile.TemporaryDirectory() as folder:
            extra = {} if every is None else {"sync_every_rows": every, "sync_interval_s": 0.0}
            store = RunStore(Path(folder), header, lambda key: key, resume=False, **extra)
            start = time.perf_counter()
            with store:
                for key, row in records:
                    store.append(key, row, histories[key])
            costs[label] = time.perf_counter() - start
            costs[f"{label}: fsyncs"] = store.n_syncs
            start = time.perf_counter()
            store.finalize()
            costs["final rewrite"] = time.perf_counter() - start
    return costs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--config", default=None, help="default: the shipped paper config")
    parser.add_argument("--keep", type=Path, default=None, help="write outputs here instead")
    args = parser.parse_args()
    print(machine())
    with tempfile.TemporaryDirectory() as temp:
        out = args.keep or Path(temp) / "out"
        command = [sys.executable, "-m", "experiments", "run"]
        command += [args.config] if args.config else []
        command += ["--out", str(out), "--jobs", str(args.jobs)]
        start = time.perf_counter()
        completed = subprocess.run(command, capture_output=True, text=True)
        wall_s = time.perf_counter() - start
        if completed.returncode != 0:
            print(completed.stderr, file=sys.stderr)
            return completed.returncode
        meta = json.loads((out / "meta.json").read_text())
        seconds, counts = _solver_seconds(out)
        builds_s = _build_seconds(args.config)
        journal = _journal_cost(out)
        n_plots = len(list((out / "plots").rglob("*.png")))
    print(completed.stdout)
    print(f"default run ({' '.join(command[2:])}): {wall_s:.2f} s wall, target <= 10 s")
    print(f"  start-up (interpreter, imports, config): {wall_s - meta['wall_time_s']:6.2f} s")
    for step, step_s in meta["phases_s"].items():
        note = f" ({n_plots} PNG files)" if step == "plots" else ""
        print(f"  {step:39s} {step_s:6.2f} s{note}")
    runs_cpu_s = args.jobs * meta["phases_s"]["runs"]
    print(f"  inside runs, CPU-seconds of {args.jobs} workers (jobs x runs = {runs_cpu_s:.2f} s):")
    for family in sorted(seconds):
        print(f"    {family:5s} rows ({counts[family]:3d}) {seconds[family]:7.2f} s")
    builds_cpu_s = args.jobs * builds_s
    print(
        f"    of the IPOPT rows, builds ≈ {builds_cpu_s:.2f} s ({builds_s:.2f} s per worker, "
        "measured apart)"
    )
    rest = runs_cpu_s - sum(seconds.values())
    print(f"    rest (pool start-up, pickling, journal appends, idle) {rest:7.2f} s")
    print(
        f"  journal, the run's rows appended again: batched fsync {journal['batched fsync']:.3f} s "
        f"({journal['batched fsync: fsyncs']} fsyncs), one fsync per row "
        f"{journal['fsync per row']:.3f} s ({journal['fsync per row: fsyncs']} fsyncs), "
        f"final sorted rewrite {journal['final rewrite']:.3f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
