"""Batched coefficient solve + exact peak check: LU vs condensed, B = 1 .. 2000.

Run: ``python benchmarks/bench_swarm_check.py``. Target: solve + exact
peaks for one swarm of 20 time vectors <= 100 µs (a 200-iteration PSO run <= 50 ms).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import machine, timeit

from delta_ocp.check.peaks import exact_peaks
from delta_ocp.problem import paper_problem
from delta_ocp.trajectory.polynomial import polynomial_abs_max
from delta_ocp.trajectory.spline_system import solve_coefficients


def previous_exact_peaks(coefficients, times):
    """The per-order loop exact_peaks was before (same candidates), kept for the ratio."""
    times = np.atleast_2d(times)[:, :, None]
    current = np.swapaxes(coefficients, -1, -2)
    peaks = []
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        for order in (1, 2, 3):
            degree = current.shape[-1] - 1
            current = current[..., 1:] * np.arange(1, degree + 1)
            peaks.append(polynomial_abs_max(current) / times**order)
    return peaks


def main() -> None:
    print(f"machine: {machine()}")
    problem = paper_problem()
    knots = problem.knots_rad
    rng = np.random.default_rng(0)
    print(f"degrees {'-'.join(map(str, problem.degrees))}, J = {knots.shape[1]}; µs per swarm")
    header = (
        f"{'B':>5} {'solve LU':>10} {'solve fast':>11} {'ratio':>6} {'peaks old':>10} "
        f"{'peaks new':>10} {'ratio':>6} {'LU+old':>9} {'fast+new':>9} {'ratio':>6} "
        f"{'evaluate':>9}"
    )
    print(header + "   (median; min in the second block)")
    rows = []
    for batch in (1, 20, 200, 2000):
        times = rng.uniform(0.05, 0.1, (batch, problem.n_segments))
        coefficients = solve_coefficients(times, knots)
        figures = {
            "lu": timeit(lambda t=times: solve_coefficients(t, knots, method="lu")),
            "fast": timeit(lambda t=times: solve_coefficients(t, knots)),
            "old": timeit(lambda c=coefficients, t=times: previous_exact_peaks(c, t)),
            "new": timeit(lambda c=coefficients, t=times: exact_peaks(c, t)),
            "lu_old": timeit(
                lambda t=times: previous_exact_peaks(solve_coefficients(t, knots, method="lu"), t)
            ),
            "fast_new": timeit(lambda t=times: exact_peaks(solve_coefficients(t, knots), t)),
            "evaluate": timeit(lambda t=times: problem.evaluate(t)),
        }
        rows.append((batch, figures))
    for which, label in ((0, "median"), (1, "min")):
        print(f"-- {label}")
        for batch, f in rows:
            us = {k: v[which] * 1e6 for k, v in f.items()}
            print(
                f"{batch:>5} {us['lu']:>10.1f} {us['fast']:>11.1f} {us['lu'] / us['fast']:>6.2f} "
                f"{us['old']:>10.1f} {us['new']:>10.1f} {us['old'] / us['new']:>6.2f} "
                f"{us['lu_old']:>9.1f} {us['fast_new']:>9.1f} "
                f"{us['lu_old'] / us['fast_new']:>6.2f} {us['evaluate']:>9.1f}"
            )
    swarm = dict(rows)[20]
    print(
        f"B=20 solve+peaks (fast+new): median {swarm['fast_new'][0] * 1e6:.1f} µs "
        f"(target <= 100 µs); 200 iterations = {swarm['fast_new'][0] * 200 * 1e3:.1f} ms, "
        f"with problem.evaluate {swarm['evaluate'][0] * 200 * 1e3:.1f} ms (target <= 50 ms)"
    )


if __name__ == "__main__":
    main()
