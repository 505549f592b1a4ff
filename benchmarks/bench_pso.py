"""Benchmark: one PSO run at the paper's settings (20 particles x 200 iterations).

Prints, measured side by side in one run on the paper problem (10 rad/s, t_i in
[0.05, 0.1] s):

- our improved and standard PSO (vectorised exact objective): median wall time;
- PySwarms ``GlobalBestPSO`` (optional: ``pip install -e ".[peers]"``) with the
  same budget and the paper's death penalty, once with a straightforward
  per-particle objective (a Python loop fitting one spline per particle) and once
  with our vectorised objective; time and quality ratios against ours.

Run: ``python benchmarks/bench_pso.py [--repeats 15]``. Target: improved PSO median
<= 50 ms on a 2-core machine. No asserts: figures only.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import delta_ocp as dk
from delta_ocp.solvers.swarm import solve_pso

INFEASIBLE_FITNESS = 1e6


def per_particle_objective(problem):
    """The objective a user would write first: one spline and one check per particle."""

    def cost(times_s: np.ndarray) -> np.ndarray:
        out = np.empty(times_s.shape[0])
        for i, t in enumerate(times_s):
            peaks = problem.spline(t).peaks()
            ok = np.all(peaks.velocity_rad_s <= problem.limits.max_velocity_rad_s)
            out[i] = t.sum() if ok else INFEASIBLE_FITNESS
        return out

    return cost


def vectorised_objective(problem):
    """Our swarm evaluation with the same death penalty, for PySwarms."""

    def cost(times_s: np.ndarray) -> np.ndarray:
        evaluation = problem.evaluate(times_s)
        return np.where(evaluation.check.feasible, evaluation.total_time_s, INFEASIBLE_FITNESS)

    return cost


def run_pyswarms(problem, objective, seed: int) -> tuple[float, float]:
    import pyswarms

    np.random.seed(seed)  # noqa: NPY002 -- PySwarms draws from numpy's global generator only
    optimizer = pyswarms.single.GlobalBestPSO(
        n_particles=20,
        dimensions=problem.n_segments,
        options={"c1": 1.49618, "c2": 1.49618, "w": 0.7298},
        bounds=(problem.lower_bounds_s, problem.upper_bounds_s),
    )
    start = time.perf_counter()
    _cost, position = optimizer.optimize(objective, iters=200, verbose=False)
    elapsed = time.perf_counter() - start
    certified = problem.evaluate(position[None]).check.feasible[0]
    return elapsed, (float(np.sum(position)) if certified else float("nan"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    problem = dk.paper_problem()
    print(f"machine: {os.cpu_count()} cores, numpy {np.__version__}")
    solve_pso(problem, seed=0)  # warm caches
    rows = {}
    for variant in ("improved", "standard"):
        runs = [solve_pso(problem, variant=variant, seed=s) for s in range(args.repeats)]
        rows[variant] = (
            statistics.median(r.wall_time_s for r in runs),
            statistics.median(r.fun for r in runs),
        )
        print(
            f"ours {variant:9s} PSO 20x200: median {1e3 * rows[variant][0]:7.1f} ms, "
            f"median total time {rows[variant][1]:.6f} s (target <= 50 ms)"
        )
    try:
        import pyswarms  # noqa: F401
    except ImportError:
        print("pyswarms not installed: pip install -e '.[peers]' for the side-by-side figures")
        return
    import logging

    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    ours_time, ours_fun = rows["standard"]
    for label, make in (
        ("per-particle", per_particle_objective),
        ("vectorised", vectorised_objective),
    ):
        runs = [
            run_pyswarms(problem, make(problem), seed) for seed in range(max(3, args.repeats // 3))
        ]
        median_time = statistics.median(r[0] for r in runs)
        median_fun = statistics.median(r[1] for r in runs)
        print(
            f"PySwarms GlobalBestPSO, {label:12s} objective: median {1e3 * median_time:7.1f} ms "
            f"({median_time / ours_time:5.1f}x ours standard), median total time "
            f"{median_fun:.6f} s (quality ratio {median_fun / ours_fun:.5f})"
        )


if __name__ == "__main__":
    main()
