"""Every timed target of issue 12 measured in one run: the figure, the target, the verdict.

Run: python benchmarks/bench_targets.py [--repeats 3] [--ik-repeats 10] [--no-run]

The figures behind the table "Where issue 12 stands" of ``benchmarks/README.md``, each
measured here the way its own benchmark measures it (fewer repeats; that benchmark
gives the detail):

- ``delta-ocp ik 0 0 750`` in a fresh interpreter, the minimum over ``--ik-repeats``
  (``bench_cli_startup.py``);
- 30 seeds of the improved PSO in one swarm on the paper case, the minimum over the
  repeats, and whether they equal the seeds run one by one bit for bit
  (``bench_pso_seeds.py``);
- the default certified IPOPT solve (``solve_ipopt`` at its defaults): the median over
  the paper's four cases, over two random 4-segment tasks and over two random
  16-segment tasks (``bench_ipopt.py``'s tasks), each task's median of the repeats;
- the build: what the first solve of each of those shapes spent building its NLPs
  (every slot-layer capacity it needed), and one NLP of the paper's shape with one
  slot layer (the minimum of at least three builds);
- the default reproduction (``delta-ocp run --jobs 2`` of the shipped paper config
  into a temporary folder, in a fresh process) and its journal's fsyncs against one
  per row (``bench_default_run.py``; ``--no-run`` skips both).

The never-miss target is no timing: the slow tests judge it
(``pytest -m slow tests/test_ipopt_random_tasks.py``, ``-k varied_tasks_1000``), so
its row says where to look. The verdicts compare the figures with the issue's
targets; on a shared machine read them with its load in mind.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from _timing import machine
from bench_cli_startup import COMMANDS, NEUTRAL_FOLDER
from bench_default_run import _journal_cost
from bench_ipopt import PAPER_CASES, random_task
from bench_pso_seeds import _same

import delta_ocp as dk
from delta_ocp.solvers.registry import solve, solve_seeds
from delta_ocp.solvers.segment_nlp.build import build_segment_time_nlp
from delta_ocp.solvers.segment_nlp.solve import solve_ipopt

IK_TARGET_S = 0.15
PSO_TARGET_S = 0.4
IPOPT_SHORT_TARGET_S = 0.020
IPOPT_LONG_TARGET_S = 0.100
BUILD_TARGET_S = 0.100
RUN_TARGET_S = 10.0


def _verdict(figure: float, target: float) -> str:
    return "met" if figure <= target else "not met"


def _row(target: str, figure: str, verdict: str) -> str:
    return f"| {target} | {figure} | {verdict} |"


def ik_row(repeats: int) -> str:
    command = COMMANDS["delta-ocp ik 0 0 750"]
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True, cwd=NEUTRAL_FOLDER)
        walls.append(time.perf_counter() - start)
    figure = f"{min(walls) * 1e3:.1f} ms min, {statistics.median(walls) * 1e3:.1f} ms median"
    return _row("`delta-ocp ik 0 0 750` <= 0.15 s", figure, _verdict(min(walls), IK_TARGET_S))


def pso_rows(repeats: int) -> list[str]:
    problem = dk.paper_problem()
    seeds = list(range(30))
    solve_seeds(problem, "improved_pso", seeds[:2])  # warm caches
    alone = [solve(problem, "improved_pso", seed=seed) for seed in seeds]
    walls, together = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        together = solve_seeds(problem, "improved_pso", seeds)
        walls.append(time.perf_counter() - start)
    same = _same(alone, together)
    return [
        _row(
            "30 seeds of the improved PSO in one swarm <= 0.4 s (paper case)",
            f"{min(walls):.3f} s min, {statistics.median(walls):.3f} s median",
            _verdict(min(walls), PSO_TARGET_S),
        ),
        _row(
            "batched seeds equal the sequential runs bit for bit",
            "identical answers, best-fitness histories and statuses" if same else "they differ",
            "met" if same else "not met",
        ),
    ]


def _ipopt_medians(problems, repeats: int) -> tuple[list[float], list[float]]:
    """Per problem: the median wall time of the repeats, and the first solve's build."""
    medians, builds = [], []
    for problem in problems:
        builds.append(solve_ipopt(problem).info["build_time_s"])
        walls = [solve_ipopt(problem).wall_time_s for _ in range(repeats)]
        medians.append(float(np.median(walls)))
    return medians, builds


def ipopt_rows(repeats: int) -> list[str]:
    paper = [dk.paper_problem(**kwargs) for kwargs in PAPER_CASES.values()]
    short = [random_task(4, seed) for seed in range(2)]
    long = [random_task(16, seed) for seed in range(2)]
    paper_s, paper_builds = _ipopt_medians(paper, repeats)
    short_s, short_builds = _ipopt_medians(short, repeats)
    long_s, long_builds = _ipopt_medians(long, repeats)
    short_all = paper_s + short_s
    smallest = min(
        build_segment_time_nlp((4, 3, 3, 4), (1,), n_slot_layers=1).build_time_s
        for _ in range(max(repeats, 3))
    )
    # A task of a shape solved before builds nothing (0 s): the random 4-segment tasks
    # share the paper cases' two shapes (velocity; velocity and acceleration).
    shape_builds = [b for b in (*paper_builds, *short_builds, *long_builds) if b > 0.0]

    def ms(values):
        return ", ".join(f"{v * 1e3:.0f}" for v in values) + " ms"

    return [
        _row(
            "IPOPT default certified solve <= 20 ms (paper, random 4 segments)",
            f"median {np.median(short_all) * 1e3:.0f} ms; paper {ms(paper_s)}; random 4: "
            f"{ms(short_s)}",
            _verdict(float(np.median(short_all)), IPOPT_SHORT_TARGET_S),
        ),
        _row(
            "IPOPT <= 100 ms at 16 segments",
            f"median {np.median(long_s) * 1e3:.0f} ms ({ms(long_s)})",
            _verdict(float(np.median(long_s)), IPOPT_LONG_TARGET_S),
        ),
        _row(
            "build <= 100 ms per shape, or cached",
            f"a shape's first solve builds {ms(shape_builds)} (the paper's two shapes, then "
            f"16 segments); one NLP of the paper's shape with one slot layer "
            f"{smallest * 1e3:.0f} ms",
            _verdict(max(shape_builds), BUILD_TARGET_S),
        ),
    ]


def run_rows() -> list[str]:
    with tempfile.TemporaryDirectory() as temp:
        out = Path(temp) / "out"
        command = [sys.executable, "-m", "experiments", "run", "--out", str(out), "--jobs", "2"]
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        wall_s = time.perf_counter() - start
        journal = _journal_cost(out)
    return [
        _row(
            "run store without one fsync per row",
            f"{journal['batched fsync: fsyncs']} fsyncs for the run's rows, "
            f"{journal['batched fsync']:.3f} s against {journal['fsync per row']:.3f} s with "
            f"one per row",
            "met"
            if journal["batched fsync: fsyncs"] < journal["fsync per row: fsyncs"]
            else "not met",
        ),
        _row(
            "default reproduction (`delta-ocp run --jobs 2`) <= 10 s",
            f"{wall_s:.1f} s",
            _verdict(wall_s, RUN_TARGET_S),
        ),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ik-repeats", type=int, default=10)
    parser.add_argument("--no-run", action="store_true", help="skip the default reproduction")
    args = parser.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)
    print(machine())
    print("| target | figure | verdict |\n|---|---|---|")
    print(ik_row(args.ik_repeats), flush=True)
    for row in pso_rows(args.repeats):
        print(row, flush=True)
    for row in ipopt_rows(args.repeats):
        print(row, flush=True)
    print(
        _row(
            "never miss on >= 1,000 seeded random tasks (4-16 segments)",
            "not a timing: `pytest -m slow tests/test_ipopt_random_tasks.py` and "
            "`-k varied_tasks_1000` (README)",
            "see the slow tests",
        )
    )
    if not args.no_run:
        for row in run_rows():
            print(row, flush=True)


if __name__ == "__main__":
    main()
