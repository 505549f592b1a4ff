"""Peers side by side: every solver on the paper task's three limit sets and the Adept cycle.

For each case the certified IPOPT 4-3-3-4 (4-3-4 on the Adept cycle) optimum is solved
first; every row then prints its median wall time, its median certified motion time over
the seeds (infeasible runs excluded, counted in ``ok``) and the quality ratio
time / optimum. On the Adept cycle it also prints the cycle time (there and back = 2 x
one way, by time reversal) and picks per minute (60 / cycle time).

TOPP-RA's path spline is the IPOPT optimum passed in (``segment_times_s``), so its wall
time is the retiming alone. Ruckig in a case without an acceleration limit is planned
with the robot's acceleration figure (marked ``*``). Needs ``pip install -e ".[peers]"``.

    python benchmarks/bench_peers.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

import numpy as np

import delta_ocp as dk
from delta_ocp.check.limits import KinematicLimits
from delta_ocp.problem import SegmentTimeProblem
from delta_ocp.robot.geometry import DeltaGeometry

SMALL_DELTA = DeltaGeometry.from_degrees(100.0, 30.0, 250.0, 550.0, joint_limits_deg=(-40, 80))


def adept_points_mm(z_mm: float) -> np.ndarray:
    """One way of the Adept cycle: 25 mm up (towards the base), 305 mm across, 25 mm down."""
    return np.array([[-152.5, 0, z_mm], [-152.5, 0, z_mm - 25], [152.5, 0, z_mm - 25],
                     [152.5, 0, z_mm]])  # fmt: skip


def cases():
    """(name, problem, acceleration figure for Ruckig, is the Adept cycle)."""
    for v, a, j, robot, points, degrees, name in (
        *((10.0, a, j, dk.PAPER_GEOMETRY, dk.PAPER_KEY_POINTS_MM, (4, 3, 3, 4), "paper")
          for a, j in ((None, None), (400.0, None), (400.0, 20_000.0))),
        *((10.0, a, j, dk.PAPER_GEOMETRY, adept_points_mm(850), (4, 3, 4), "adept paper robot")
          for a, j in ((None, None), (400.0, None), (400.0, 20_000.0))),
        *((15.0, a, j, SMALL_DELTA, adept_points_mm(500), (4, 3, 4), "adept small Delta")
          for a, j in ((None, None), (800.0, None), (800.0, 40_000.0))),
    ):  # fmt: skip
        limits = KinematicLimits(v, a, j)
        problem = SegmentTimeProblem(np.array(points), limits, (0.01, 0.1), degrees, robot)
        label = f"{name}: v {v:g}" + (f", a {a:g}" if a else "") + (f", j {j:g}" if j else "")
        yield label, problem, 400.0 if robot is dk.PAPER_GEOMETRY else 800.0, "adept" in name


def rows(optimum_s, acceleration_figure):
    """(label, solver, options, seeded) for every row."""
    toppra = {"segment_times_s": list(optimum_s), "n_grid_intervals": 100}
    ruckig = {"max_acceleration_if_unlimited_rad_s2": acceleration_figure}
    return [
        ("improved PSO (paper) 20x200", "improved_pso", None, True),
        ("standard PSO 20x200", "standard_pso", None, True),
        ("IPOPT, exact constraints", "ipopt", None, True),
        ("SciPy DE, NonlinearConstraint", "differential_evolution", None, True),
        ("CMA-ES, exact penalty", "cma_es", None, True),
        ("PySwarms GlobalBest, w 0.9->0.4", "pyswarms", None, True),
        ("TOPP-RA optimum path, scaled", "toppra", toppra, False),
        ("TOPP-RA optimum path, UNSCALED", "toppra", {**toppra, "scale_to_feasible": False},
         False),
        ("TOPP-RA const-accel, scaled", "toppra", {**toppra, "parametrizer": "const_accel"},
         False),
        ("TOPP-RA clamped cubic, scaled", "toppra", {**toppra, "path": "cubic"}, False),
        ("Ruckig rest at each key point", "ruckig", ruckig, False),
        ("Ruckig pick->place (IGNORES PATH)", "ruckig", {**ruckig, "mode": "pick_to_place"},
         False),
    ]  # fmt: skip


def run_case(label, problem, acceleration_figure, adept, n_seeds) -> None:
    optimum = dk.solve(problem, "ipopt", seed=0)
    print(f"\n## {label} (optimum {optimum.fun:.6f} s, certified {optimum.success})")
    header = f"{'solver':36s} {'wall ms':>9s} {'ok':>5s} {'time s':>9s} {'ratio':>7s}"
    print(header + ("  cycle s  picks/min" if adept else "  note"))
    for name, solver, options, seeded in rows(optimum.x, acceleration_figure):
        seeds = range(n_seeds) if seeded else range(1)
        results = [dk.solve(problem, solver, seed=s, options=options) for s in seeds]
        wall_ms = 1e3 * statistics.median(r.wall_time_s for r in results)
        ok = [r.fun for r in results if r.success]
        line = f"{name:36s} {wall_ms:9.1f} {len(ok):>2d}/{len(results):<2d}"
        if not ok:
            worst = max(r.max_violation for r in results)
            print(f"{line} {results[0].fun:9.6f} {'-':>7s}  infeasible: max violation {worst:.3g}")
            continue
        median = statistics.median(ok)
        line += f" {median:9.6f} {median / optimum.fun:7.4f}"
        if adept:
            line += f"  {2 * median:7.4f}  {60 / (2 * median):8.1f}"
        note = "*" if solver == "ruckig" and problem.limits.max_acceleration_rad_s2 is None else ""
        print(line + ("  " + note if note else ""))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds per seeded solver")
    args = parser.parse_args()
    print(f"date: {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC")
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}, "
          f"python {platform.python_version()}, numpy {np.__version__}")  # fmt: skip
    dk.solve(dk.paper_problem(), "ipopt")  # build CasADi's solvers once, outside the timings
    start = time.perf_counter()
    for case in cases():
        run_case(*case, args.seeds)
    print(f"\ntotal {time.perf_counter() - start:.0f} s; * = Ruckig planned with the robot's "
          "acceleration figure (the case has no acceleration limit)")  # fmt: skip


if __name__ == "__main__":
    main()
