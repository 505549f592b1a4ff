"""How good is the 4-3-3-4 at all: the time-optimal control answer on the paper task.

Run: python benchmarks/bench_ocp.py [--grid 10 20 40 80] [--repeats 3]

Prints, for the paper task (10 rad/s, 400 rad/s^2, t_i in [0.01, 0.1] s), the certified
OCP time at each N (grid refinement), the Opti build time, the first solve (which
includes CasADi's nlpsol creation) and the median repeat solve; then the headline
ratio (certified 4-3-3-4 optimum) / (OCP time) for v = 10 rad/s alone, with 400 rad/s^2,
and with 400 rad/s^2 and 20,000 rad/s^3, next to the per-joint lower bound.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import delta_ocp as dk
from delta_ocp.check.limits import KinematicLimits
from delta_ocp.check.lower_bound import per_joint_lower_bound

BOUNDS_S = (0.01, 0.1)

LIMITS = {
    "v = 10 rad/s": KinematicLimits(10.0),
    "v = 10, a = 400": KinematicLimits(10.0, 400.0),
    "v = 10, a = 400, j = 20000": KinematicLimits(10.0, 400.0, 20000.0),
}


def _problem(limits):
    paper = dk.paper_problem(time_bounds_s=BOUNDS_S)
    return dk.SegmentTimeProblem(paper.key_points_mm, limits, time_bounds_s=BOUNDS_S)


def grid_study(grid, repeats: int) -> None:
    problem = _problem(LIMITS["v = 10, a = 400"])
    print("grid refinement, paper task, v = 10 rad/s, a = 400 rad/s^2")
    print("   N  time_s        certified  build_s  first_s  solve_s(median)  nit")
    for n in grid:
        first = dk.solve(problem, "ocp", options={"n_intervals": n})
        solves = [
            dk.solve(problem, "ocp", options={"n_intervals": n}).info["solve_time_s"]
            for _ in range(repeats)
        ]
        print(
            f"{n:4d}  {first.fun:.9f}  {first.success!s:9s}  {first.info['build_time_s']:7.3f}"
            f"  {first.info['solve_time_s']:7.3f}  {np.median(solves):15.3f}  {first.nit:4d}"
        )


def guess_study(n: int) -> None:
    problem = _problem(LIMITS["v = 10, a = 400"])
    dk.solve(problem, "ocp", options={"n_intervals": n})  # build and warm the cache
    for guess in ("spline", "ipopt"):
        start = time.perf_counter()
        result = dk.solve(problem, "ocp", options={"n_intervals": n, "initial_guess": guess})
        wall = time.perf_counter() - start
        print(
            f"initial_guess={guess:6s} N={n}: time {result.fun:.9f} s, OCP solve "
            f"{result.info['solve_time_s']:.3f} s, wall (incl. the guess) {wall:.3f} s, "
            f"nit {result.nit}"
        )


def headline(n: int) -> None:
    print(f"\nthe cost of the polynomial family (OCP at N = {n}), paper task, t_i in {BOUNDS_S}")
    print("limits                        4-3-3-4_s  OCP_s      ratio  bound_s  spline_ok ocp_ok")
    for label, limits in LIMITS.items():
        problem = _problem(limits)
        spline = dk.solve(problem, "ipopt")
        ocp = dk.solve(problem, "ocp", options={"n_intervals": n})
        bound = per_joint_lower_bound(problem.knots_rad, limits).bound_s
        print(
            f"{label:28s}  {spline.fun:.6f}   {ocp.fun:.6f}   {spline.fun / ocp.fun:.4f}"
            f"  {bound:.6f}  {spline.success!s:9s} {ocp.success}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grid", type=int, nargs="+", default=[10, 20, 40, 80])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--headline-n", type=int, default=40)
    args = parser.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)
    grid_study(args.grid, args.repeats)
    guess_study(args.headline_n)
    headline(args.headline_n)


if __name__ == "__main__":
    main()
