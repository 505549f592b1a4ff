"""Sweep throughput on each executor, and peak memory against the number of tasks.

Usage::

    python benchmarks/bench_sweep.py [--tasks 150] [--rss-tasks 1000 10000]

1. Throughput, side by side in one run: the same sweep (``--tasks`` tasks × improved and
   standard PSO 20 × 60, 4..8 segments) with ``--jobs 1``, ``--jobs 2`` and a 2-worker
   Dask ``LocalCluster`` (loopback), each in a fresh process so imports and the cluster's
   start are counted; work units per second and the ratio to ``--jobs 1``. The rows of
   the three runs are compared (timing columns aside).
2. Peak RSS of the sweep process and of its largest worker for each ``--rss-tasks``
   count, with a cheap solver only (standard PSO 10 × 10, 4..8 segments) so that 10,000
   tasks take minutes, not hours: memory depends on the number of rows, not their cost.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from _timing import machine

TEMPLATE = """name = "bench"
plots = false

[sweep]
tasks = {tasks}
seed = 5
segments = [4, 8]

[[limits]]
name = "v10_a400"
max_velocity_rad_s = 10.0
max_acceleration_rad_s2 = 400.0
segment_time_bounds_s = [0.01, 0.1]

{solvers}
"""
THROUGHPUT_SOLVERS = """
[solvers.improved_pso]
particles = 20
iterations = 60
seeds = 1

[solvers.standard_pso]
particles = 20
iterations = 60
seeds = 1
"""
CHEAP_SOLVER = """
[solvers.standard_pso]
particles = 10
iterations = 10
seeds = 1
"""
RSS = re.compile(r"peak RSS: (\d+) MB \(this process\)(?:, (\d+) MB \(largest worker\))?")


def run(config: Path, out: Path, *options) -> tuple[float, str]:
    command = [sys.executable, "-m", "experiments", "sweep", str(config), "--out", str(out)]
    start = time.perf_counter()
    done = subprocess.run([*command, "--no-plots", *options], capture_output=True, text=True)
    wall_s = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr}")
    return wall_s, done.stdout


def rows(out: Path) -> pd.DataFrame:
    frame = pd.read_csv(out / "runs.csv", dtype=str, keep_default_na=False)
    return frame.drop(columns=["wall_time_s"])


def throughput(folder: Path, tasks: int) -> None:
    config = folder / "throughput.toml"
    config.write_text(TEMPLATE.format(tasks=tasks, solvers=THROUGHPUT_SOLVERS))
    units = 2 * tasks
    print(f"\nthroughput: {tasks} tasks x 2 PSO (20 x 60) = {units} units, 4..8 segments")
    results = {}
    for name, options in (
        ("--jobs 1", ("--jobs", "1")),
        ("--jobs 2", ("--jobs", "2")),
        ("dask LocalCluster, 2 workers", ("--jobs", "2", "--executor", "dask")),
    ):
        out = folder / name.replace(" ", "_").replace(",", "")
        wall_s, _ = run(config, out, *options)
        results[name] = (wall_s, out)
    base = units / results["--jobs 1"][0]
    for name, (wall_s, _) in results.items():
        rate = units / wall_s
        print(f"  {name:30s} {wall_s:7.1f} s  {rate:6.1f} units/s  x{rate / base:.2f} vs --jobs 1")
    reference = rows(results["--jobs 1"][1])
    same = all(rows(out).equals(reference) for _, out in results.values())
    print(f"  rows identical on the three (timing aside): {same}")


def peak_rss(folder: Path, counts) -> None:
    print("\npeak RSS, standard PSO 10 x 10 only, --jobs 2 (MB: sweep process, largest worker)")
    for tasks in counts:
        config = folder / f"rss{tasks}.toml"
        config.write_text(TEMPLATE.format(tasks=tasks, solvers=CHEAP_SOLVER))
        wall_s, stdout = run(config, folder / f"rss{tasks}", "--jobs", "2")
        match = RSS.search(stdout)
        own, worker = (match.group(1), match.group(2)) if match else ("?", "?")
        print(f"  {tasks:6d} tasks: {own:>5s} MB, {worker or '?':>5s} MB  ({wall_s:.0f} s)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=150)
    parser.add_argument("--rss-tasks", type=int, nargs="*", default=[1000, 10000])
    args = parser.parse_args()
    print(machine())
    with tempfile.TemporaryDirectory() as temp:
        throughput(Path(temp), args.tasks)
        peak_rss(Path(temp), args.rss_tasks)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
