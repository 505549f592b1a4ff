"""The time-optimal control solver: exact references, certified motions, bracketed times."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

import delta_ocp as dk
from delta_ocp.check.limits import KinematicLimits
from delta_ocp.check.lower_bound import per_joint_lower_bound
from delta_ocp.errors import DeltaOCPError
from delta_ocp.solvers.ocp import OCPOptions, optimal_motion


def _paper(**limits):
    return dk.paper_problem(time_bounds_s=(0.01, 0.1), **limits)


def _random_problem(seed: int, jerk=None):
    """Key points from FK of random joint angles inside the range (the paper geometry)."""
    geometry = dk.PAPER_GEOMETRY
    low, high = geometry.joint_limits_rad
    rng = np.random.default_rng(seed)
    while True:
        angles = rng.uniform(low + 0.1, high - 0.1, size=(5, 3))
        try:
            points = dk.forward_kinematics(angles, geometry)
            return dk.SegmentTimeProblem(
                points,
                KinematicLimits(10.0, 400.0, jerk),
                time_bounds_s=(0.005, 1.0),
                geometry=geometry,
            )
        except DeltaOCPError:
            continue


def _assert_motion(problem, result):
    """Certified, through every key point within 1e-9 rad, at rest, continuous, limits met."""
    assert result.success, result.message
    motion = result.trajectory
    at_keys = motion.position(motion.breakpoints_s[list(motion.key_point_breaks)])
    assert np.max(np.abs(at_keys - problem.knots_rad)) <= 1e-9
    ends = motion.breakpoints_s[[0, -1]]
    assert np.max(np.abs(motion.velocity(ends))) <= 1e-9
    assert np.max(np.abs(motion.acceleration(ends))) <= 1e-6
    # Independent of the certificate: piece ends against the next piece's start, and
    # a dense sample of |q'| against the limit.
    coefficients = np.swapaxes(motion.coefficients, 1, 2)  # (P, J, D + 1), normalised
    h = motion.durations_s
    for order in (0, 1):
        left = np.array(
            [
                P.polyval(1.0, P.polyder(c.T, order)) / h[k] ** order
                for k, c in enumerate(coefficients)
            ]
        )
        right = np.array(
            [
                P.polyval(0.0, P.polyder(c.T, order)) / h[k] ** order
                for k, c in enumerate(coefficients)
            ]
        )
        assert np.max(np.abs(left[:-1] - right[1:])) <= 1e-9
    dense = motion.sample(20001)
    limit = problem.limits.max_velocity_rad_s
    assert np.max(np.abs(dense["velocity_rad_s"]) / limit) <= 1.0 + 1e-9


def test_options_are_validated():
    problem = _paper(max_velocity_rad_s=10)
    with pytest.raises(DeltaOCPError, match=r"ocp\.n_intervals must be in \[2, 400\], got 1"):
        dk.solve(problem, "ocp", options={"n_intervals": 1})
    with pytest.raises(DeltaOCPError, match=r"ocp\.initial_guess must be one of"):
        dk.solve(problem, "ocp", options={"initial_guess": "pso"})
    assert OCPOptions().n_intervals == 20


def test_one_joint_double_s_is_reached_on_its_own_grid():
    # 1 rad at 10 rad/s, 400 rad/s^2, 20000 rad/s^3: the double-S profile switches at
    # 0.02, 0.025, 0.045, 0.1, 0.12, 0.125, 0.145 s (by hand, see test_lower_bound),
    # all multiples of 0.005 s = 0.145 s / 29: with 29 intervals it is representable.
    limits = KinematicLimits(10.0, 400.0, 20000.0, n_joints=1)
    motion = optimal_motion(np.array([[0.0], [1.0]]), limits, (-5.0, 5.0), OCPOptions(29))
    assert motion.phase_durations_s[0] == pytest.approx(0.145, rel=1e-7)


def test_one_joint_bang_coast_bang_is_approached_from_above():
    # Without a jerk limit the optimum is 0.125 s (by hand: 1 rad, 10 rad/s, 400 rad/s^2);
    # continuous acceleration needs one interval to swing from +A to -A, so the time
    # decreases towards it as the grid is refined, never below.
    limits = KinematicLimits(10.0, 400.0, n_joints=1)
    times = [
        optimal_motion(np.array([[0.0], [1.0]]), limits, (-5, 5), OCPOptions(n)).phase_durations_s[
            0
        ]
        for n in (10, 40)
    ]
    assert 0.125 < times[1] < times[0] < 0.125 * 1.15
    assert times[1] < 0.125 * 1.03


def test_paper_task_is_certified_between_the_bound_and_the_spline():
    problem = _paper(max_velocity_rad_s=10, max_acceleration_rad_s2=400)
    result = dk.solve(problem, "ocp", options={"n_intervals": 10})
    _assert_motion(problem, result)
    bound = per_joint_lower_bound(problem.knots_rad, problem.limits).bound_s
    # 0.2486 s: the certified 4-3-3-4 optimum (benchmarks/README, tests/test_nlp.py).
    assert bound < result.fun < 0.2486


def test_jerk_limited_paper_task_is_certified():
    problem = _paper(max_velocity_rad_s=10, max_acceleration_rad_s2=400)
    problem = dk.SegmentTimeProblem(
        problem.key_points_mm, KinematicLimits(10.0, 400.0, 20000.0), time_bounds_s=(0.01, 0.1)
    )
    result = dk.solve(problem, "ocp", options={"n_intervals": 10})
    _assert_motion(problem, result)
    assert result.jerk_ratio <= 1.0 + 1e-9
    assert result.fun > per_joint_lower_bound(problem.knots_rad, problem.limits).bound_s


def _bracketed(seed: int, n_intervals: int):
    problem = _random_problem(seed)
    spline = dk.solve(problem, "ipopt")
    result = dk.solve(problem, "ocp", options={"n_intervals": n_intervals})
    _assert_motion(problem, result)
    bound = per_joint_lower_bound(problem.knots_rad, problem.limits).bound_s
    assert bound <= result.fun
    if spline.success:
        assert result.fun <= spline.fun


@pytest.mark.parametrize("seed", [0])
def test_random_tasks_bracketed(seed):
    _bracketed(seed, 10)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1, 23))
def test_random_tasks_bracketed_slow(seed):
    _bracketed(seed, 20)
