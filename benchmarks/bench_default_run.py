"""Wall time of the default run (``delta-ocp run``: the paper config, all solvers and plots).

Target on the 2-core reference machine: <= 60 s for 30 seeds of both PSO variants plus
IPOPT and all plots. Usage::

    python benchmarks/bench_default_run.py [--jobs N] [--config NAME_OR_PATH] [--keep DIR]

Runs the CLI in a fresh process (so imports and CasADi builds are counted) into a
temporary folder, prints the wall time, the per-solver medians from summary.csv and
the time spent in solver calls.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--config", default=None, help="default: the shipped paper config")
    parser.add_argument("--keep", type=Path, default=None, help="write outputs here instead")
    args = parser.parse_args()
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
        solver_s = defaultdict(float)
        counts = defaultdict(int)
        with open(out / "runs.csv", newline="") as handle:
            for row in csv.DictReader(handle):
                solver_s[row["solver"]] += float(row["wall_time_s"] or 0.0)
                counts[row["solver"]] += 1
        print(completed.stdout)
        print(f"default run ({' '.join(command[2:])}): {wall_s:.1f} s wall, target <= 60 s")
        for solver, seconds in solver_s.items():
            print(f"  {solver:14s} {counts[solver]:3d} runs, {seconds:7.2f} s inside the solver")
        print(f"  plots: {len(list((out / 'plots').rglob('*.png')))} PNG files")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
