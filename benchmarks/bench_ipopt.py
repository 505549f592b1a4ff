"""Wall time of IPOPT segment-time solves: one-time build cost, then certified solves.

Run: python benchmarks/bench_ipopt.py [--repeats 30]
Prints the build cost per problem shape (every slot-layer capacity the first solve
needed) and the median wall time of one certified solve (solvers already built),
single start (upper bounds) and multi-start (+3 random).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from delta_ocp.problem import paper_problem
from delta_ocp.solvers.segment_nlp.solve import solve_ipopt

CASES = {
    "paper 10 rad/s, t in [0.05, 0.1]": {},
    "paper 10 rad/s, t in [0.01, 0.1]": {"time_bounds_s": (0.01, 0.1)},
    "paper 10 rad/s + 400 rad/s^2": {"max_acceleration_rad_s2": 400.0},
    "paper 10 rad/s + 400 rad/s^2, t in [0.01, 0.1]": {
        "max_acceleration_rad_s2": 400.0,
        "time_bounds_s": (0.01, 0.1),
    },
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)
    for label, kwargs in CASES.items():
        problem = paper_problem(**kwargs)
        build_s = solve_ipopt(problem).info["build_time_s"]  # fills the cache
        lines = []
        for name, n_random in (("single start", 0), ("multi-start (1+3)", 3)):
            times, result = [], None
            for _ in range(args.repeats):
                result = solve_ipopt(problem, n_random_starts=n_random)
                times.append(result.wall_time_s)
            assert result.success
            lines.append(
                f"  {name:18s} median {np.median(times) * 1e3:6.1f} ms  "
                f"(min {np.min(times) * 1e3:5.1f}, max {np.max(times) * 1e3:5.1f})  "
                f"nit {result.nit:3d}  rounds {result.info['rounds']}  "
                f"total {result.fun:.10f} s  max_violation {result.max_violation:.2e}  "
                f"lambda-1 {result.info['scale'] - 1.0:.1e}"
            )
        print(f"{label}: build {build_s * 1e3:.0f} ms")
        print("\n".join(lines))
        print(f"  x = {np.array2string(result.x, precision=6)}")


if __name__ == "__main__":
    main()
