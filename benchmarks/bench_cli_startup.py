"""Benchmark: start-up of ``delta-ocp ik 0 0 750`` in a fresh process, side by side.

Each command runs ``--repeats`` times in a fresh interpreter, interleaved so all see the
same load; min and median wall time:

- ``python -c pass``: the floor (``ik`` solves its one point in plain floats);
- ``python -c "import numpy"``: what ``ik`` cost above the floor while it used NumPy;
- ``delta-ocp ik 0 0 750`` as it is (only [robot] read, lazy imports);
- the same answer the way ``ik`` used to get it: the whole config parsed (every case's
  problem built, every solver module imported) and the runner imported.

With ``--instructions`` (needs valgrind) each command also runs once under callgrind:
instruction counts do not depend on the machine's load, so on a busy machine their
ratio to the NumPy import, times the NumPy import's minimum wall time, estimates the
idle wall time better than the timings themselves.

Run: ``python benchmarks/bench_cli_startup.py [--repeats 15] [--instructions]``.
Target: ``ik`` <= 0.15 s.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from _timing import machine

EAGER_IK = (
    "import experiments.runner\n"
    "from experiments.cli import resolve_config\n"
    "from delta_ocp import inverse_kinematics\n"
    "import numpy as np\n"
    "config, _ = resolve_config(None)\n"
    "point = np.array([0.0, 0.0, 750.0])\n"
    "angles = np.degrees(inverse_kinematics(point, config.robot.geometry()))\n"
    "print(' '.join(f'{a:.4f}' for a in angles))\n"
)

#: Commands run from here, not from the repository root: ``-m experiments`` there would
#: import the source tree (a different, slower path) instead of the installed package.
NEUTRAL_FOLDER = tempfile.gettempdir()

COMMANDS = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
    "delta-ocp ik 0 0 750": [sys.executable, "-m", "experiments", "ik", "0", "0", "750"],
    "ik the eager way (whole config, runner)": [sys.executable, "-c", EAGER_IK],
}


def instructions(command: list[str]) -> int:
    """Instructions executed by ``command`` under valgrind's callgrind (one BLAS thread)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    wrapped = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *command]
    stderr = subprocess.run(
        wrapped, check=True, capture_output=True, text=True, env=env, cwd=NEUTRAL_FOLDER
    ).stderr
    return int(re.search(r"Collected : (\d+)", stderr).group(1))


def print_instructions(floor_s: float) -> None:
    counts = {name: instructions(command) for name, command in COMMANDS.items()}
    numpy_count = counts["python -c 'import numpy'"]
    for name, count in counts.items():
        ratio = count / numpy_count
        print(
            f"{name:42s} {count / 1e6:7.1f} M instructions ({ratio:4.2f}x numpy import;"
            f" x {1e3 * floor_s:.1f} ms = {1e3 * ratio * floor_s:6.1f} ms)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--instructions", action="store_true", help="count under callgrind")
    args = parser.parse_args()
    print(machine())
    times = {name: [] for name in COMMANDS}
    for _ in range(args.repeats):
        for name, command in COMMANDS.items():
            start = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True, cwd=NEUTRAL_FOLDER)
            times[name].append(time.perf_counter() - start)
    floor = min(times["python -c 'import numpy'"])
    for name, values in times.items():
        print(
            f"{name:42s} min {1e3 * min(values):6.1f} ms, median "
            f"{1e3 * statistics.median(values):6.1f} ms ({min(values) / floor:4.2f}x numpy import)"
        )
    ik, eager = (
        min(times["delta-ocp ik 0 0 750"]),
        min(times["ik the eager way (whole config, runner)"]),
    )
    print(f"ik: {eager / ik:.2f}x faster than the eager way; target <= 150 ms")
    if args.instructions:
        if shutil.which("valgrind") is None:
            print("--instructions: valgrind not found (apt-get install valgrind)")
        else:
            print_instructions(floor)


if __name__ == "__main__":
    main()
