"""The per-joint lower bound against hand-computed bang-bang and double-S times, and Ruckig."""

from __future__ import annotations

import math

import numpy as np
import pytest

import delta_ocp as dk
from delta_ocp.check.limits import KinematicLimits
from delta_ocp.check.lower_bound import (
    bang_coast_bang_time,
    double_s_time,
    envelope_time,
    joint_runs,
    per_joint_lower_bound,
)


def test_bang_coast_bang_by_hand():
    # V^2 / A = 0.25 rad <= 1 rad: accelerate 10/400 = 0.025 s, coast 0.75 rad at 10 rad/s
    # (0.075 s), decelerate 0.025 s: 0.125 s.
    assert bang_coast_bang_time(1.0, 10.0, 400.0) == pytest.approx(0.125, rel=1e-14)
    # 0.04 rad < 0.25 rad: bang-bang, half the distance in t = sqrt(0.02 / 400) = 0.01 s.
    assert bang_coast_bang_time(0.04, 10.0, 400.0) == pytest.approx(0.02, rel=1e-14)
    assert bang_coast_bang_time(1.0, 10.0) == pytest.approx(0.1, rel=1e-14)


def test_double_s_by_hand():
    # 1 rad, 10 rad/s, 400 rad/s^2, 20000 rad/s^3: jerk ramps of A/J = 0.02 s gain
    # A^2 / 2J = 4 rad/s each, so 0 -> 10 rad/s is 0.02 + 0.005 + 0.02 = 0.045 s covering
    # 10 * 0.045 / 2 = 0.225 rad; up and down cover 0.45 rad, the 0.55 rad left take
    # 0.055 s at 10 rad/s: 2 * 0.045 + 0.055 = 0.145 s.
    assert double_s_time(1.0, 10.0, 400.0, 20000.0) == pytest.approx(0.145, rel=1e-14)
    # 0.04 rad: four jerk ramps of T/4 = 0.01 s (peak 200 rad/s^2 < A, 2 rad/s < V) cover
    # 2 J (T/4)^3 = 2 * 20000 * 1e-6 = 0.04 rad: T = 0.04 s.
    assert double_s_time(0.04, 10.0, 400.0, 20000.0) == pytest.approx(0.04, rel=1e-12)
    # 0.3825 rad: A is reached (peak v >= A^2 / J = 8 rad/s), V is not; the peak solves
    # 0.3825 = v (0.02 + v / 400), so v = 9 rad/s and T = 2 (0.02 + 9 / 400) = 0.085 s.
    assert double_s_time(0.3825, 10.0, 400.0, 20000.0) == pytest.approx(0.085, rel=1e-12)


def test_envelope_bound_lies_between_bang_bang_and_double_s():
    for distance in (0.01, 0.2, 1.0, 3.0):
        bcb = bang_coast_bang_time(distance, 10.0, 400.0)
        s_curve = double_s_time(distance, 10.0, 400.0, 20000.0)
        for start, end in ((True, True), (True, False), (False, False)):
            envelope = envelope_time(
                distance, 10.0, 400.0, 20000.0, start_at_rest=start, end_at_rest=end
            )
            assert bcb - 1e-12 <= envelope <= s_curve + 1e-12
        free = envelope_time(distance, 10.0, 400.0, 20000.0, start_at_rest=False, end_at_rest=False)
        assert free == pytest.approx(bcb, rel=1e-9)  # q'' free at both ends: no jerk cost


def test_runs_merge_same_direction_steps():
    np.testing.assert_allclose(joint_runs([0.0, 0.5, 1.0, 0.5, 2.0, 2.0]), [1.0, 0.5, 1.5])


def test_per_joint_bound_on_the_paper_task():
    problem = dk.paper_problem(max_velocity_rad_s=10, max_acceleration_rad_s2=400)
    bound = per_joint_lower_bound(problem.knots_rad, problem.limits)
    # Joint 1 runs up 0.0643 rad (bang-bang 2 sqrt(0.0643 / 400)) then down 1.3260 rad
    # (1.3260 / 10 + 10 / 400).
    up, down = 0.86356644 - 0.79925211, 0.86356644 + 0.46246515
    assert bound.binding_joint == 0
    assert bound.bound_s == pytest.approx(2 * math.sqrt(up / 400) + down / 10 + 0.025, rel=1e-6)
    assert bound.bound_s == pytest.approx(0.1830, abs=5e-5)


def test_jerk_limit_only_raises_the_bound():
    knots = dk.paper_problem().knots_rad
    plain = per_joint_lower_bound(knots, KinematicLimits(10.0, 400.0)).per_joint_s
    jerk = per_joint_lower_bound(knots, KinematicLimits(10.0, 400.0, 20000.0)).per_joint_s
    assert np.all(jerk >= plain - 1e-15)


def test_double_s_matches_ruckig_on_random_one_joint_cases():
    ruckig = pytest.importorskip("ruckig")
    rng = np.random.default_rng(3)
    for _ in range(30):
        distance = float(np.exp(rng.uniform(np.log(1e-3), np.log(3.0))))
        v, a, j = (float(x) for x in rng.uniform([2, 50, 2e3], [20, 800, 1e5]))
        otg = ruckig.Ruckig(1)
        inp, traj = ruckig.InputParameter(1), ruckig.Trajectory(1)
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
        inp.target_position, inp.target_velocity, inp.target_acceleration = [distance], [0.0], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
        assert otg.calculate(inp, traj) == ruckig.Result.Working
        assert double_s_time(distance, v, a, j) == pytest.approx(traj.duration, rel=1e-8)
        # with a jerk so large it does not matter, Ruckig's time is the bang-coast-bang one
        inp.max_jerk = [1e9]
        assert otg.calculate(inp, traj) == ruckig.Result.Working
        bcb = bang_coast_bang_time(distance, v, a)
        assert bcb - 1e-12 <= traj.duration <= bcb + 2 * a / 1e9  # two ramps of A / J at most
