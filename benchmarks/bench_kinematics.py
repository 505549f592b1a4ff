"""Numeric IK / FK throughput vs CasADi Function evaluation; the Jacobian's cost.

Then the Jacobian as it is (singularity screened by the closed-form Frobenius
condition number, the SVD only near the threshold) against the same Jacobian with
``np.linalg.cond`` (an SVD) of every point, side by side on the samples of one run's
Cartesian metrics (a 0.26 s paper motion at 10 kHz); the effector velocity
``cartesian_velocity`` (the adjugate, one right-hand side) against ``jacobian @ q'``
(LAPACK, three right-hand sides) on the same samples; and ``cartesian_metrics`` itself,
which every run row pays, with two of its parts beside their earlier forms (the samples
evaluated piece by piece against the gathered form; the gate distance per edge against
(N, E, 3) temporaries).

Run: ``python benchmarks/bench_kinematics.py``. Target: numeric IK
>= 2 million points/s at N = 10^6.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import machine, timeit

from delta_ocp.analysis.cartesian import (
    cartesian_metrics,
    distance_to_polyline_mm,
    sample_times_s,
)
from delta_ocp.problem import paper_problem
from delta_ocp.robot import kinematics
from delta_ocp.robot.kinematics import (
    cartesian_velocity,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
)
from delta_ocp.robot.kinematics_symbolic import build_fk_function, build_ik_function
from delta_ocp.solvers.registry import solve
from delta_ocp.tasks.gate_path import PAPER_KEY_POINTS_MM


def workspace_points(rng, count: int) -> np.ndarray:
    """Return (count, 3) reachable points, mm: the key points' box, jittered."""
    key = np.array(PAPER_KEY_POINTS_MM)
    low, high = key.min(axis=0), key.max(axis=0)
    return rng.uniform(low, high, (count, 3))


def main() -> None:
    print(f"machine: {machine()}")
    rng = np.random.default_rng(0)
    ik, fk = build_ik_function(), build_fk_function()
    print("M points/s, each as median then min: N, numeric IK, numeric FK, CasADi ik.map(N)")
    for count in (10**3, 10**5, 10**6):
        points = workspace_points(rng, count)
        angles = inverse_kinematics(points)
        ik_t = timeit(lambda p=points: inverse_kinematics(p), repeats=5, min_time_s=0.5)
        fk_t = timeit(lambda a=angles: forward_kinematics(a), repeats=5, min_time_s=0.5)
        mapped = ik.map(count)
        columns = points.T.copy()
        map_t = timeit(lambda c=columns, f=mapped: f(c), repeats=5, min_time_s=0.5)
        print(
            f"{count:>8} {count / ik_t[0] / 1e6:>5.2f} {count / ik_t[1] / 1e6:>4.2f} "
            f"{count / fk_t[0] / 1e6:>5.2f} {count / fk_t[1] / 1e6:>4.2f} "
            f"{count / map_t[0] / 1e6:>10.2f} {count / map_t[1] / 1e6:>9.2f}"
        )
        if count == 10**6:
            ratio = map_t[0] / ik_t[0]
            print(f"numeric IK at N=1e6: {count / ik_t[0] / 1e6:.2f} M points/s (target >= 2)")
            print(f"numeric IK vs CasADi .map(N): {ratio:.1f}x faster")
    point = workspace_points(rng, 1)[0]
    single = timeit(lambda: ik(point), repeats=7, min_time_s=0.2)
    single_np = timeit(lambda: inverse_kinematics(point), repeats=7, min_time_s=0.2)
    single_fk = timeit(lambda: fk(inverse_kinematics(point)), repeats=7, min_time_s=0.2)
    print(
        f"one point: CasADi IK call {single[0] * 1e6:.1f} µs (min {single[1] * 1e6:.1f}), "
        f"numeric IK {single_np[0] * 1e6:.1f} µs (min {single_np[1] * 1e6:.1f}), "
        f"CasADi FK(numeric IK) {single_fk[0] * 1e6:.1f} µs"
    )
    jacobian_figures()


def jacobian_with_svd(angles, geometry):
    """The Jacobian as before the screen: FK again, and np.linalg.cond of every point."""
    screened = kinematics._condition_numbers
    kinematics._condition_numbers = lambda matrices, _adjugate=None: np.linalg.cond(matrices)
    try:
        return jacobian(angles, geometry)
    finally:
        kinematics._condition_numbers = screened


def jacobian_figures() -> None:
    problem = paper_problem()
    trajectory = solve(problem, "standard_pso", seed=0).trajectory
    angles = trajectory.position(sample_times_s(trajectory))
    points = forward_kinematics(angles, problem.geometry)
    same = np.array_equal(
        jacobian(angles, problem.geometry, points_mm=points),
        jacobian_with_svd(angles, problem.geometry),
    )
    svd = timeit(lambda: jacobian_with_svd(angles, problem.geometry), repeats=7, min_time_s=0.2)
    screen = timeit(
        lambda: jacobian(angles, problem.geometry, points_mm=points), repeats=7, min_time_s=0.2
    )
    rates = trajectory.velocity(sample_times_s(trajectory))

    def velocity_by_jacobian():
        return np.einsum("nij,nj->ni", jacobian(angles, problem.geometry, points_mm=points), rates)

    by_jacobian = timeit(
        velocity_by_jacobian,
        repeats=7,
        min_time_s=0.2,
    )
    by_adjugate = timeit(
        lambda: cartesian_velocity(angles, rates, problem.geometry, points_mm=points),
        repeats=7,
        min_time_s=0.2,
    )
    product = np.einsum("nij,nj->ni", jacobian(angles, problem.geometry), rates)
    gap = np.max(np.abs(cartesian_velocity(angles, rates, problem.geometry) - product))
    metrics = timeit(
        lambda: cartesian_metrics(trajectory, problem.key_points_mm, problem.geometry),
        repeats=7,
        min_time_s=0.2,
    )
    print(
        f"Jacobian of {len(angles)} samples: SVD of every point {svd[0] * 1e3:.2f} ms "
        f"(min {svd[1] * 1e3:.2f}), screened with the points given {screen[0] * 1e3:.2f} ms "
        f"(min {screen[1] * 1e3:.2f}): {svd[1] / screen[1]:.1f}x; identical: {same}"
    )
    print(
        f"effector velocity of the same samples: jacobian @ q' {by_jacobian[0] * 1e3:.2f} ms "
        f"(min {by_jacobian[1] * 1e3:.2f}), cartesian_velocity {by_adjugate[0] * 1e3:.2f} ms "
        f"(min {by_adjugate[1] * 1e3:.2f}): {by_jacobian[1] / by_adjugate[1]:.1f}x; "
        f"largest difference {gap:.1e} mm/s (peak {np.max(np.abs(product)):.0f})"
    )
    print(f"cartesian_metrics of one run: {metrics[0] * 1e3:.2f} ms (min {metrics[1] * 1e3:.2f})")
    metric_parts(trajectory, problem, points)


def polyline_distance_by_einsum(points, vertices) -> np.ndarray:
    """The gate distance as it was before the sixteenth pass: (N, E, 3) temporaries."""
    starts, edges = vertices[:-1], np.diff(vertices, axis=0)
    lengths_sq = np.einsum("ej,ej->e", edges, edges)
    offsets = points[:, None, :] - starts[None]
    along = np.einsum("nej,ej->ne", offsets, edges) / np.where(lengths_sq > 0, lengths_sq, 1.0)
    nearest = starts[None] + np.clip(along, 0.0, 1.0)[..., None] * edges[None]
    return np.min(np.linalg.norm(points[:, None, :] - nearest, axis=-1), axis=1)


def metric_parts(trajectory, problem, points) -> None:
    """Two parts of the metrics side by side with their earlier forms.

    The samples evaluated piece by piece (sorted times) against the gathered form, which
    the same times in reverse order take (the same work, the same bits); the gate distance
    one edge at a time against the (N, E, 3) form.
    """
    times = sample_times_s(trajectory)
    backwards = times[::-1]

    def by_piece():
        return trajectory.position(times), trajectory.velocity(times)

    def gathered():
        return trajectory.position(backwards), trajectory.velocity(backwards)

    same = all(np.array_equal(a, b[::-1]) for a, b in zip(by_piece(), gathered(), strict=True))
    piece = timeit(by_piece, repeats=7, min_time_s=0.2)
    gather = timeit(gathered, repeats=7, min_time_s=0.2)
    print(
        f"position and velocity of the samples: by piece {piece[0] * 1e3:.3f} ms "
        f"(min {piece[1] * 1e3:.3f}), gathered {gather[0] * 1e3:.3f} ms (min "
        f"{gather[1] * 1e3:.3f}): {gather[1] / piece[1]:.1f}x; identical: {same}"
    )
    vertices = np.asarray(problem.key_points_mm, dtype=float)
    gap = np.max(
        np.abs(
            distance_to_polyline_mm(points, vertices)
            - polyline_distance_by_einsum(points, vertices)
        )
    )
    edge = timeit(lambda: distance_to_polyline_mm(points, vertices), repeats=7, min_time_s=0.2)
    einsum = timeit(
        lambda: polyline_distance_by_einsum(points, vertices), repeats=7, min_time_s=0.2
    )
    print(
        f"gate distance of the samples: per edge {edge[0] * 1e3:.3f} ms (min "
        f"{edge[1] * 1e3:.3f}), (N, E, 3) einsum {einsum[0] * 1e3:.3f} ms (min "
        f"{einsum[1] * 1e3:.3f}): {einsum[1] / edge[1]:.1f}x; largest difference {gap:.1e} mm"
    )


if __name__ == "__main__":
    main()
