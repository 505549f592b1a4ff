"""Property tests (hypothesis) over random valid geometries and the sweep's random tasks.

Every check is independent of the code under test: key points are checked by forward
kinematics of their joint angles against the joint range, motions by the local-time
Eq. (11) solver and a dense sample (``conftest``), which share none of the package's
spline, peak or range code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import dense_abs_max, independent_violation, reference_local_coefficients
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from delta_ocp import DeltaGeometry, DeltaOCPError, KinematicLimits
from delta_ocp.robot.kinematics import forward_kinematics, inverse_kinematics
from delta_ocp.solvers.registry import solve
from delta_ocp.tasks.random_tasks import LimitSet, TaskRanges, random_gate_task

DENSE = 2001  # samples per segment
PAPER = DeltaGeometry.from_degrees(205.0, 50.0, 400.0, 1000.0)
LIMIT_SET = LimitSet(KinematicLimits(10.0, 400.0), (0.01, 0.1))

geometries = st.builds(
    lambda base, effector, upper, lower: DeltaGeometry.from_degrees(base, effector, upper, lower),
    st.floats(120.0, 300.0),
    st.floats(20.0, 100.0),
    st.floats(250.0, 500.0),
    st.floats(600.0, 1200.0),
)


def dense_angles(problem, times) -> np.ndarray:
    """Joint angles sampled densely over the whole motion, (samples, J)."""
    s = np.linspace(0.0, 1.0, DENSE)
    pieces = reference_local_coefficients(problem.knots_rad, times, problem.degrees)
    samples = [
        np.polynomial.polynomial.polyval(s * t, c, tensor=True).T
        for t, c in zip(times, pieces, strict=True)
    ]
    return np.concatenate(samples)


def dense_peak_ratio(problem, times) -> float:
    """max over orders, segments and joints of the sampled |q^(r)| / limit."""
    pieces = reference_local_coefficients(problem.knots_rad, times, problem.degrees)
    worst = 0.0
    for t, c in zip(times, pieces, strict=True):
        unit_time = c * t ** np.arange(c.shape[0])[:, None]  # coefficients in s = tau / t
        for order in problem.limits.active_orders:
            peak = dense_abs_max(unit_time, order, DENSE) / t**order
            worst = max(worst, float(np.max(peak / problem.limits.by_order(order))))
    return worst


@settings(deadline=None, max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(
    geometry=geometries,
    seed=st.integers(0, 2**32 - 1),
    index=st.integers(0, 10**6),
    low_segments=st.integers(4, 9),
)
def test_generator_never_emits_a_task_outside_the_joint_range(geometry, seed, index, low_segments):
    ranges = TaskRanges(
        xy_mm=(-0.5 * geometry.lower_arm_mm, 0.5 * geometry.lower_arm_mm),
        z_mm=(0.5 * geometry.lower_arm_mm, 1.1 * geometry.lower_arm_mm),
        segments=(low_segments, low_segments + 3),
    )
    try:
        task = random_gate_task(geometry, ranges, [LIMIT_SET], seed=seed, index=index)
    except DeltaOCPError:  # no valid draw in these ranges for this geometry: nothing emitted
        event("no task in these ranges")
        return
    event(f"redrawn: {task.redraws.total > 0}")
    low, high = geometry.joint_limits_rad
    # Key points: the joint angles IK gives close the loop (FK returns the point) and lie in
    # the range; the motion at the upper bounds stays in the range on a dense sample.
    angles = inverse_kinematics(task.key_points_mm, geometry, check_limits=False)
    np.testing.assert_allclose(forward_kinematics(angles, geometry), task.key_points_mm, atol=1e-6)
    assert np.all((angles >= low) & (angles <= high))
    problem = task.problem(LIMIT_SET, geometry)
    motion = dense_angles(problem, problem.upper_bounds_s)
    assert np.all((motion >= low - 1e-12) & (motion <= high + 1e-12))
    assert ranges.segments[0] <= task.n_segments <= ranges.segments[1]
    assert task.degrees == (4, *([3] * (task.n_segments - 2)), 4)


@settings(deadline=None, max_examples=60)
@given(
    geometry=geometries,
    angles_deg=st.lists(st.floats(-35.0, 75.0), min_size=3, max_size=3),
)
def test_fk_ik_round_trip_on_random_valid_geometries(geometry, angles_deg):
    angles = np.radians(angles_deg)
    try:
        point = forward_kinematics(angles, geometry)
    except DeltaOCPError:  # the three spheres do not meet: no pose to round-trip
        assume(False)
    # Each arm has two joint angles reaching the point (the two roots of its half-angle
    # equation); IK's branch +1 gives the paper's. On a random geometry a pose may put an arm
    # on the other root (e.g. R 298, r 20, L1 273, L2 600 mm at (0, -28, -35) deg, arm 3),
    # so the drawn angle must be one of the two roots, and IK's pose must close the loop.
    ik = inverse_kinematics(point, geometry, check_limits=False)
    other = inverse_kinematics(point, geometry, check_limits=False, branch=-1, assembly=None)
    on_a_root = np.isclose(ik, angles, atol=1e-8) | np.isclose(other, angles, atol=1e-8)
    assert np.all(on_a_root)
    event(f"an arm on the other root: {not np.allclose(ik, angles, atol=1e-8)}")
    np.testing.assert_allclose(forward_kinematics(ik, geometry), point, atol=1e-6)
    # Independent of both: every rod has its length L2 between elbow and wrist.
    for pose in (angles, ik):
        for arm, phi in enumerate(geometry.arm_angles_rad):
            radial = np.array([math.cos(phi), math.sin(phi), 0.0])
            reach = geometry.base_radius_mm + geometry.upper_arm_mm * math.cos(pose[arm])
            elbow = reach * radial
            elbow[2] = geometry.upper_arm_mm * math.sin(pose[arm])
            wrist = point + geometry.effector_radius_mm * radial
            assert np.linalg.norm(wrist - elbow) == pytest.approx(geometry.lower_arm_mm, abs=1e-7)


@settings(deadline=None, max_examples=60)
@given(
    seed=st.integers(0, 2**32 - 1),
    fractions=st.lists(st.floats(0.1, 1.0), min_size=12, max_size=12),
)
def test_certificate_never_accepts_a_motion_a_dense_sample_shows_violating(seed, fractions):
    ranges = TaskRanges(segments=(4, 8))
    task = random_gate_task(PAPER, ranges, [LIMIT_SET], seed=seed, index=0)
    problem = task.problem(LIMIT_SET, PAPER)
    times = np.array(fractions[: task.n_segments]) * 0.1
    times = np.clip(times, *problem.time_bounds_s)
    certificate = problem.certify(problem.spline(times), times)
    ratio = dense_peak_ratio(problem, times)
    angles = dense_angles(problem, times)
    low, high = PAPER.joint_limits_rad
    sampled_violation = max(
        ratio - 1.0,
        float(np.max(low - angles)) / (high - low),
        float(np.max(angles - high)) / (high - low),
    )
    event(f"certified feasible: {certificate.feasible}")
    if certificate.feasible:
        assert sampled_violation <= 1e-9 + 1e-12
    # The exact peaks are never below what a sample sees (so the two agree on violations).
    assert certificate.max_violation >= sampled_violation - 1e-12


SOLVERS = {
    "improved_pso": {"n_particles": 10, "n_iterations": 30},
    "standard_pso": {"n_particles": 10, "n_iterations": 30},
    "differential_evolution": {"population_size": 8, "n_generations": 20},
    "ipopt": {"n_random_starts": 0, "max_rounds": 6},
}


@settings(deadline=None, max_examples=6, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_a_solvers_certified_result_passes_an_independent_check(solver, seed):
    task = random_gate_task(PAPER, TaskRanges(segments=(4, 6)), [LIMIT_SET], seed=seed, index=0)
    problem = task.problem(LIMIT_SET, PAPER)
    result = solve(problem, solver, seed=0, options=SOLVERS[solver])
    event(f"certified: {result.success}")
    if not result.success:
        return
    lower, upper = problem.time_bounds_s
    assert np.all((result.x >= lower) & (result.x <= upper))
    assert independent_violation(problem, result.x) <= 1e-9 + 1e-11
    assert result.fun == pytest.approx(float(np.sum(result.x)), abs=1e-12)
