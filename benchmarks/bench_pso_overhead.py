"""Benchmark: per-iteration overhead of the ``pso.minimize`` loop itself.

The objective is a trivial vectorised sphere in d = 4 (the paper problem's dimension), so
almost all of the run is PSO machinery: schedule, velocity/position updates, bound
handling, evaluation checks, best updates, state records and history. Prints, for swarm
sizes B = 20 and B = 200 at N = 200 iterations and both variants:

- the median wall time of a whole run (``PSOResult.wall_time_s``);
- the median cost of one sphere call on a (B, d) array, timed separately;
- the overhead per iteration, ``(run - (N + 1) * objective) / N``.

Target: overhead <= ~100 µs per iteration at B = 20 (a 20 x 200 run with a ~20 ms
objective within 50 ms). No asserts: figures only.

Run: ``python benchmarks/bench_pso_overhead.py [--repeats 30]``. To compare with another
copy of the package (e.g. a snapshot of an older ``pso/``), put its parent directory first
on ``PYTHONPATH``; the script prints which ``pso`` it imported.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import pso

DIMENSION = 4
N_ITERATIONS = 200
LOWER = np.full(DIMENSION, 0.05)
UPPER = np.full(DIMENSION, 0.10)
CENTRE = np.array([0.06, 0.07, 0.08, 0.09])


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum((x - CENTRE) ** 2, axis=1)


def objective_cost_s(n_particles: int, repeats: int = 2000) -> float:
    """Median wall time of one sphere call on a (B, d) array, in seconds."""
    x = np.random.default_rng(0).uniform(LOWER, UPPER, size=(n_particles, DIMENSION))
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        sphere(x)
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def run_cost_s(n_particles: int, variant: str, repeats: int) -> float:
    """Median wall time of a whole B x N run on the sphere, in seconds."""
    options = pso.PSOOptions(n_particles=n_particles, n_iterations=N_ITERATIONS)
    pso.minimize(sphere, LOWER, UPPER, variant=variant, options=options, seed=0)  # warm up
    return statistics.median(
        pso.minimize(sphere, LOWER, UPPER, variant=variant, options=options, seed=s).wall_time_s
        for s in range(repeats)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores, numpy {np.__version__}; pso from {pso.__file__}")
    print(f"sphere, d = {DIMENSION}, N = {N_ITERATIONS} iterations, median of {args.repeats} runs")
    for n_particles in (20, 200):
        t_obj = objective_cost_s(n_particles)
        for variant in ("improved", "standard"):
            t_run = run_cost_s(n_particles, variant, args.repeats)
            overhead = (t_run - (N_ITERATIONS + 1) * t_obj) / N_ITERATIONS
            print(
                f"B = {n_particles:3d} {variant:8s}: run {1e3 * t_run:6.2f} ms, "
                f"objective {1e6 * t_obj:5.1f} µs/call, "
                f"PSO overhead {1e6 * overhead:6.1f} µs/iteration"
            )


if __name__ == "__main__":
    main()
