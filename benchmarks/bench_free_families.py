"""Which rule fixes the free coefficients of a richer family for a swarm (times only)?

Run: python benchmarks/bench_free_families.py [--seeds 5]

For 4-4-4-4, 4-5-5-4 and 5-5-5-5 on the paper task (t_i in [0.01, 0.1] s) and three limit
sets, the improved PSO (20 x 200) is run with the free coordinates z fixed per time vector
by four rules, side by side in one run: z = 0 (the minimum-norm member) and the member
minimising the integrated squared velocity (r = 1), acceleration (r = 2) or jerk (r = 3)
(``SplineFamily.minimum_jerk_free``). Prints the median certified time per rule over the
seeds (NaN: no certified run). The problem's rule (``SegmentTimeProblem.free_rule_order``:
r = 2 with an acceleration limit, else r = 1) is the best in 8 of the 9 rows and within
0.3 % of the best in the ninth (5-5-5-5 with a jerk limit, where r = 3 wins).
"""

from __future__ import annotations

import argparse

import numpy as np

import delta_ocp as dk
from delta_ocp.problem import SegmentTimeProblem

LIMITS = {
    "v10": dk.KinematicLimits(10.0),
    "v10_a400": dk.KinematicLimits(10.0, 400.0),
    "v10_a400_j20000": dk.KinematicLimits(10.0, 400.0, 20000.0),
}
RULES = ("min_norm", 1, 2, 3)


class _RuleProblem(SegmentTimeProblem):
    """The same problem with another rule for z (benchmark only)."""

    rule: object = "min_norm"

    def free_coefficients(self, segment_times_s):
        if self.rule == "min_norm":
            times = np.atleast_2d(segment_times_s)
            return np.zeros((times.shape[0], self.family.n_free, self.knots_rad.shape[1]))
        return self.family.minimum_jerk_free(segment_times_s, self.knots_rad, self.rule)


def _median_time(degrees, limits, rule, seeds) -> float:
    problem = _RuleProblem(np.array(dk.PAPER_KEY_POINTS_MM), limits, (0.01, 0.1), degrees)
    object.__setattr__(problem, "rule", rule)
    times = [dk.solve(problem, "improved_pso", seed=s) for s in range(seeds)]
    certified = [r.fun for r in times if r.success]
    return float(np.median(certified)) if certified else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    print(f"improved PSO 20 x 200, median certified time (s) over {args.seeds} seeds")
    print(f"{'family':<9} {'limits':<16}" + "".join(f"{r!s:>12}" for r in RULES))
    for degrees in ((4, 4, 4, 4), (4, 5, 5, 4), (5, 5, 5, 5)):
        for name, limits in LIMITS.items():
            row = [_median_time(degrees, limits, rule, args.seeds) for rule in RULES]
            family = "-".join(map(str, degrees))
            print(f"{family:<9} {name:<16}" + "".join(f"{v:>12.6f}" for v in row), flush=True)


if __name__ == "__main__":
    main()
