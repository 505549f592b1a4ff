"""Benchmark: 30 seeds of a PSO one after the other against the same seeds in one swarm.

Side by side in one run, on the paper case (10 rad/s, t_i in [0.05, 0.1] s) and on the
wide box (t_i in [0.01, 0.1] s), 20 particles x 200 iterations per seed, through the
registry (``delta_ocp.solve`` per seed against ``solve_seeds`` for all): wall time of
the 30 seeds (min and median of the repeats, alternating the two paths) and the ratio;
it also checks that both paths return the same answers bit for bit. Then
``problem.evaluate``'s cost per time vector at B = 20 and B = 600 (30 seeds x 20).

Run: ``python benchmarks/bench_pso_seeds.py [--seeds 30] [--repeats 5]``. Target: 30
seeds of the improved PSO <= 0.4 s on the paper case. No asserts: figures only.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _timing import machine, timeit

import delta_ocp as dk
from delta_ocp.solvers.registry import solve, solve_seeds


def _one_by_one(problem, solver, seeds):
    return [solve(problem, solver, seed=seed) for seed in seeds]


def _timed(function, *args):
    start = time.perf_counter()
    out = function(*args)
    return time.perf_counter() - start, out


def _same(a, b) -> bool:
    return all(
        np.array_equal(x.x, y.x)
        and np.array_equal(x.history["best_fitness"], y.history["best_fitness"])
        and x.status == y.status
        for x, y in zip(a, b, strict=True)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    seeds = list(range(args.seeds))
    print(machine())
    for lower in (0.05, 0.01):
        problem = dk.paper_problem(time_bounds_s=(lower, 0.1))
        for solver in ("improved_pso", "standard_pso"):
            solve_seeds(problem, solver, seeds[:2])  # warm caches
            sequential, joint = [], []
            for _ in range(args.repeats):  # alternate, so both see the same load
                elapsed, alone = _timed(_one_by_one, problem, solver, seeds)
                sequential.append(elapsed)
                elapsed, together = _timed(solve_seeds, problem, solver, seeds)
                joint.append(elapsed)
            print(
                f"t_i >= {lower:g} s, {solver:12s} {args.seeds} seeds: one by one "
                f"{min(sequential):.3f} s (median {statistics.median(sequential):.3f}), "
                f"one swarm {min(joint):.3f} s (median {statistics.median(joint):.3f}); "
                f"ratio {min(sequential) / min(joint):.2f}x (medians "
                f"{statistics.median(sequential) / statistics.median(joint):.2f}x); "
                f"identical answers: {_same(alone, together)}"
            )
    problem = dk.paper_problem()
    rng = np.random.default_rng(0)
    for batch in (20, 20 * args.seeds):
        times = rng.uniform(0.05, 0.1, (batch, problem.n_segments))
        median, best = timeit(lambda t=times: problem.evaluate(t))
        print(
            f"problem.evaluate at B = {batch:4d}: {1e6 * best / batch:5.2f} µs per vector "
            f"(median {1e6 * median / batch:5.2f})"
        )
    print("target: 30 seeds of improved_pso on the paper case (t_i >= 0.05 s) <= 0.4 s")


if __name__ == "__main__":
    main()
