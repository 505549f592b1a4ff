"""Cheap options for the OCP solve at N = 40 (target: under 1 s of solve time), side by side.

Run: python benchmarks/bench_ocp_options.py [--repeats 3]

Paper task, 10 rad/s + 400 rad/s^2, N = 40. Each variant is solved once (CasADi builds
and expands the NLP), then ``--repeats`` more times, the variants interleaved so the load
is shared; printed: the median repeat solve time (IPOPT only, ``info["solve_time_s"]``),
its ratio to the default, the iterations and the certified time (which must not change).

Variants: the shipped setting (MUMPS with AMD ordering, ``mumps_pivot_order`` 0, and the
4-3-3-4 spline at bang-bang times as the guess); MUMPS's automatic ordering (7, IPOPT's
default, the setting before AMD was adopted); the certified 4-3-3-4 IPOPT optimum as the
guess (``initial_guess = "ipopt"``; its own solve is not counted); METIS ordering (5);
IPOPT's ``mu_strategy`` monotone; and no NLP scaling.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import delta_ocp as dk
from delta_ocp.solvers.ocp import OCPOptions, _ipopt_guess, _spline_guess, optimal_motion


@dataclasses.dataclass(frozen=True)
class _TunedOptions(OCPOptions):
    extra: tuple = ()

    def ipopt_options(self) -> dict:
        return {**super().ipopt_options(), **dict(self.extra)}


VARIANTS = {
    "default (AMD, the shipped setting)": ("spline", ()),
    "mumps_pivot_order 7 (MUMPS's automatic choice)": ("spline", (("ipopt.mumps_pivot_order", 7),)),
    "guess = 4-3-3-4 optimum": ("ipopt", ()),
    "mumps_pivot_order 5 (METIS)": ("spline", (("ipopt.mumps_pivot_order", 5),)),
    "mu_strategy monotone": ("spline", (("ipopt.mu_strategy", "monotone"),)),
    "nlp_scaling_method none": ("spline", (("ipopt.nlp_scaling_method", "none"),)),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    paper = dk.paper_problem(time_bounds_s=(0.01, 0.1))
    problem = dk.SegmentTimeProblem(
        paper.key_points_mm, dk.KinematicLimits(10.0, 400.0), time_bounds_s=(0.01, 0.1)
    )
    guesses = {"spline": _spline_guess(problem), "ipopt": _ipopt_guess(problem)}
    runs = {name: [] for name in VARIANTS}
    for repeat in range(args.repeats + 1):
        for name, (guess, extra) in VARIANTS.items():
            options = _TunedOptions(n_intervals=40, extra=extra)
            motion = optimal_motion(
                problem.knots_rad,
                problem.limits,
                problem.geometry.joint_limits_rad,
                options,
                guesses[guess],
            )
            if repeat:  # the first solve includes building and expanding the NLP
                runs[name].append(motion)
    base = np.median([m.info["solve_time_s"] for m in runs[next(iter(VARIANTS))]])
    print("paper task, v 10 rad/s + a 400 rad/s^2, N = 40; repeat solves (IPOPT time)")
    print(
        f"{'variant':<48}{'solve (s)':>10}{'/ default':>11}{'iters':>7}{'certified time (s)':>20}"
    )
    for name, motions in runs.items():
        solve = np.median([m.info["solve_time_s"] for m in motions])
        total = problem.certify(motions[-1].trajectory)
        print(
            f"{name:<48}{solve:>10.3f}{solve / base:>11.2f}{motions[-1].info['iterations']:>7}"
            f"{motions[-1].trajectory.duration_s:>14.6f} {'ok' if total.feasible else 'NOT'}"
        )


if __name__ == "__main__":
    main()
