"""Certified IPOPT segment-time solves, new path against the old one, by number of segments.

Run: python benchmarks/bench_ipopt.py [--repeats 3] [--segments 4 6 8 12 16] [--tasks 2]

"default" is today's default: the cheapest of 256 exactly scaled random shapes, then
the upper bounds and 3 random starts, the slot rows following the peak
(``slot_correction``); "scaled alone" is the first start only (fast, but it missed a
9-segment task by 6.7 %: a local optimum); "two near" is the sweeps' cheap policy (the
scaled start and the cheapest scaled rate shape, no raw start: it misses that task
too); "old" is the policy before the scaled start (``LEGACY_STARTS``: upper bounds +
3 random starts, first-order exchange). For each problem it prints the build time of
the NLPs the first solve needed (every slot-layer capacity; corrected and first-order
rows are separate builds), then the median wall time over the repeats of each policy,
with the certified totals, the relative gap of the default to the best policy, and
how far the two near starts are from the optimum. Last, per segment count and for
slot-layer capacities 1 and 4, one NLP's whole build beside the construction of its
warm solver with derivatives of its own against the cold solver's, reused (the build's
choice).

The problems: the paper's four cases, then for each segment count random reachable
tasks (forward kinematics of random joint angles, 4-3-...-3-4, random velocity limits
and, in every other task, acceleration limits, t_i in [0.01, 0.6] s), seeded.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from _timing import machine

import delta_ocp as dk
from delta_ocp.problem import paper_problem
from delta_ocp.solvers.segment_nlp.build import (
    _DERIVATIVE_OPTIONS,
    IPOPT_OPTIONS,
    WARM_START_OPTIONS,
    build_segment_time_nlp,
)
from delta_ocp.solvers.segment_nlp.solve import (
    LEGACY_STARTS,
    solve_ipopt,
)
from delta_ocp.solvers.starts import (
    RATE_STREAM,
    SAMPLE_STREAM,
    rate_shape_starts,
    scaled_sample_starts,
)

PAPER_CASES = {
    "paper v10 t[0.05,0.1]": {},
    "paper v10 t[0.01,0.1]": {"time_bounds_s": (0.01, 0.1)},
    "paper v10 a400 t[0.05,0.1]": {"max_acceleration_rad_s2": 400.0},
    "paper v10 a400 t[0.01,0.1]": {"max_acceleration_rad_s2": 400.0, "time_bounds_s": (0.01, 0.1)},
}

POLICIES = {
    "default (1+1+3)": {},
    "scaled alone": {"n_random_starts": 0, "include_upper_start": False},
    "two near (sweeps)": {"n_random_starts": 0, "include_upper_start": False, "n_rate_shapes": 256},
    "old default (1+3)": {**LEGACY_STARTS, "slot_correction": False},
}


def random_task(n_segments: int, seed: int) -> dk.SegmentTimeProblem:
    """A reachable random task of ``n_segments`` (4-3-...-3-4), seeded."""
    rng = np.random.default_rng([12, n_segments, seed])
    degrees = (4, *(3,) * (n_segments - 2), 4)
    while True:
        angles = rng.uniform(np.radians(-35.0), np.radians(75.0), size=(n_segments + 1, 3))
        velocity = rng.uniform(3.0, 15.0, size=3)
        acceleration = rng.uniform(100.0, 800.0, size=3) if seed % 2 else None
        try:
            points = dk.forward_kinematics(angles)
            limits = dk.KinematicLimits(velocity, acceleration)
            return dk.SegmentTimeProblem(points, limits, time_bounds_s=(0.01, 0.6), degrees=degrees)
        except dk.DeltaOCPError:
            continue


def _build_time(problem, options) -> float:
    start = time.perf_counter()
    result = solve_ipopt(problem, **options)
    first = time.perf_counter() - start
    return result.info["build_time_s"], first


def measure(label: str, problem, repeats: int) -> dict:
    """Print one problem's line per policy; return {policy: (median s, total s)}."""
    builds = {
        "new": _build_time(problem, POLICIES["default (1+1+3)"]),
        "old": _build_time(problem, POLICIES["old default (1+3)"]),
    }
    print(
        f"{label} ({problem.n_segments} segments): build new {builds['new'][0] * 1e3:.0f} ms, "
        f"old {builds['old'][0] * 1e3:.0f} ms (first solve incl. build "
        f"{builds['new'][1] * 1e3:.0f} / {builds['old'][1] * 1e3:.0f} ms)"
    )
    out = {}
    for name, options in POLICIES.items():
        walls, result = [], None
        for _ in range(repeats):
            result = solve_ipopt(problem, **options)
            walls.append(result.wall_time_s)
        total = result.fun if result.success else np.inf
        out[name] = (float(np.median(walls)), total)
        print(
            f"  {name:19s} median {np.median(walls) * 1e3:7.1f} ms (min {np.min(walls) * 1e3:7.1f})"
            f"  {result.status.value:13s} total {total:.10f} s  rounds {result.info['rounds']}"
        )
    new = out["default (1+1+3)"]
    best = min(total for _, total in out.values())
    if np.isfinite(best):
        print("  " + _start_quality(problem, best))
        gap = (new[1] - best) / best
        print(
            f"  old/default time {out['old default (1+3)'][0] / new[0]:.1f}x; certified "
            f"total (default - best of the policies) / best = {gap:.1e}"
        )
    out["build"] = builds
    return out


def _start_quality(problem, best: float) -> str:
    """The two near starts' totals over the certified optimum (seed 0's pools)."""
    parts = []
    pools = (
        ("random", scaled_sample_starts, SAMPLE_STREAM),
        ("rate", rate_shape_starts, RATE_STREAM),
    )
    for name, pool, stream in pools:
        start = pool(problem, np.random.default_rng([0, stream]), 256, 1e-9)
        parts.append(f"{name} {start.sum() / best:.3f}" if start.size else f"{name} none")
    return "start / optimum: " + ", ".join(parts)


def _median_built(build_times) -> float:
    """Median over the problems whose first solve built its NLPs (0: a shape seen before)."""
    built = [t for t in build_times if t > 0.0]
    return float(np.median(built)) if built else float("nan")


def warm_solver_construction(n_segments: int, capacity: int, repeats: int) -> str:
    """The warm nlpsol built with its own derivatives against the cold one's, side by side."""
    import casadi as ca

    degrees = (4, *(3,) * (n_segments - 2), 4)
    nlp = build_segment_time_nlp(degrees, (1, 2), n_slot_layers=capacity)
    oracle, warm = nlp.solver.oracle(), {**IPOPT_OPTIONS, **WARM_START_OPTIONS}
    shared = {key: nlp.solver.get_function(name) for key, name in _DERIVATIVE_OPTIONS.items()}
    own, reused = [], []
    for _ in range(repeats):  # alternate, so both see the same load
        start = time.perf_counter()
        ca.nlpsol("own", "ipopt", oracle, warm)
        own.append(time.perf_counter() - start)
        start = time.perf_counter()
        ca.nlpsol("shared", "ipopt", oracle, {**warm, **shared})
        reused.append(time.perf_counter() - start)
    return (
        f"  n={n_segments:2d} capacity {capacity}: whole build {nlp.build_time_s * 1e3:6.0f} ms;"
        f" warm solver own derivatives {min(own) * 1e3:6.1f} ms, shared {min(reused) * 1e3:6.1f}"
        f" ms ({min(own) / min(reused):.1f}x)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--segments", type=int, nargs="+", default=[4, 6, 8, 12, 16])
    parser.add_argument("--tasks", type=int, default=2, help="random tasks per segment count")
    args = parser.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)
    print(machine())
    rows = []
    for label, kwargs in PAPER_CASES.items():
        rows.append((4, "paper", measure(label, paper_problem(**kwargs), args.repeats)))
    for n in args.segments:
        for seed in range(args.tasks):
            rows.append(
                (
                    n,
                    "random",
                    measure(f"random n={n} seed={seed}", random_task(n, seed), args.repeats),
                )
            )
    print(
        "\nmedian over the problems of each group (ms): default | scaled alone | two near |"
        " old | old/default; build corrected | first-order (ms)"
    )
    groups = [("paper", 4)] + [("random", n) for n in args.segments]
    for kind, n in groups:
        group = [r for m, k, r in rows if k == kind and m == n]
        if not group:
            continue
        new, alone, near, old = (np.median([r[name][0] for r in group]) * 1e3 for name in POLICIES)
        build_new = _median_built([r["build"]["new"][0] for r in group]) * 1e3
        build_old = _median_built([r["build"]["old"][0] for r in group]) * 1e3
        print(
            f"  {kind:6s} n={n:2d}: {new:7.1f} | {alone:7.1f} | {near:7.1f} | {old:8.1f} |"
            f" {old / new:5.1f}x;"
            f" build {build_new:6.0f} | {build_old:6.0f}"
        )
    print(
        "\nbuild of one NLP (expressions, cold solver, warm solver reusing the cold one's"
        " gradient, Jacobian and Hessian) and the warm solver alone, min of the repeats:"
    )
    for n in args.segments:
        for capacity in (1, 4):
            print(warm_solver_construction(n, capacity, args.repeats))


if __name__ == "__main__":
    main()
