"""The segment-time NLP with free coefficients and with a free via point, against plain 4-3-3-4.

Run: python benchmarks/bench_extended_nlp.py

On the paper task (10 rad/s + 400 rad/s^2, t_i in [0.01, 0.1] s), in one run: the plain
certified IPOPT solve (``ipopt``), then ``ipopt_free`` with the 4-4-4-4 family, with a
free via point (mid point within +-150, +-100, +-50 mm), and with the via point and the
lift heights (-30 ... +40 mm) under the clearance plane z >= 790 mm between the lift
points. Each is solved twice: the first call includes building the CasADi NLP, the
second is a cached repeat. Prints total time, build time, wall times and the ratios.
"""

from __future__ import annotations

import time

import numpy as np

import delta_ocp as dk
from delta_ocp.tasks.clearance import ClearancePlane

BOX = [[-150.0, -100.0, -50.0], [150.0, 100.0, 50.0]]
VARIANTS = {
    "plain 4-3-3-4 (ipopt)": ("ipopt", {}),
    "4-4-4-4 free coefficients": ("ipopt_free", {"degrees": [4, 4, 4, 4]}),
    "4-3-3-4 free via point": ("ipopt_free", {"via_box_mm": BOX}),
    "via point + lift heights": ("ipopt_free", {"via_box_mm": BOX, "lift_range_mm": [-30, 40]}),
}


def main() -> None:
    problem = dk.SegmentTimeProblem(
        np.array(dk.PAPER_KEY_POINTS_MM),
        dk.KinematicLimits(10.0, 400.0),
        (0.01, 0.1),
        clearance=ClearancePlane((0.0, 0.0, 790.0), (0.0, 0.0, 1.0)),
    )
    rows = {}
    for name, (solver, options) in VARIANTS.items():
        walls = []
        for _ in range(2):
            start = time.perf_counter()
            result = dk.solve(problem, solver, options=options)
            walls.append(time.perf_counter() - start)
        rows[name] = (result, walls)
    base_time, base_wall = rows["plain 4-3-3-4 (ipopt)"][0].fun, rows["plain 4-3-3-4 (ipopt)"][1][1]
    print(
        f"{'variant':<28}{'total (s)':>11}{'/ plain':>9}{'first (s)':>11}{'repeat (s)':>12}"
        f"{'/ plain':>9}  status"
    )
    for name, (result, walls) in rows.items():
        print(
            f"{name:<28}{result.fun:>11.6f}{result.fun / base_time:>9.4f}{walls[0]:>11.2f}"
            f"{walls[1]:>12.2f}{walls[1] / base_wall:>9.1f}  {result.status}"
        )


if __name__ == "__main__":
    main()
