"""SegmentTimeProblem: batch evaluation against one spline at a time, and validation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from delta_ocp import (
    PAPER_KEY_POINTS_MM,
    DeltaOCPError,
    JointLimitError,
    KinematicLimits,
    UnreachablePointError,
    fit_spline,
    gate_path,
    inverse_kinematics,
)
from delta_ocp.problem import SegmentTimeProblem, paper_problem


@pytest.fixture(scope="module")
def problem():
    return paper_problem(max_acceleration_rad_s2=500.0)


def test_paper_problem_reads_the_paper_as_docs_paper_md(problem):
    assert problem.degrees == (4, 3, 3, 4)
    assert problem.time_bounds_s == (0.05, 0.1)
    np.testing.assert_array_equal(problem.lower_bounds_s, [0.05] * 4)
    np.testing.assert_array_equal(problem.upper_bounds_s, [0.1] * 4)
    np.testing.assert_array_equal(problem.limits.max_velocity_rad_s, [10.0] * 3)
    np.testing.assert_allclose(
        problem.knots_rad, inverse_kinematics(np.array(PAPER_KEY_POINTS_MM)), atol=0
    )
    with pytest.raises(ValueError, match="read-only"):
        problem.knots_rad[0, 0] = 0.0


def test_batch_evaluate_equals_each_row_fitted_alone(problem):
    times = np.random.default_rng(31).uniform(0.03, 0.15, size=(64, 4))
    evaluation = problem.evaluate(times)
    np.testing.assert_allclose(evaluation.total_time_s, times.sum(axis=1), rtol=1e-15)
    for b, row in enumerate(times):
        single = fit_spline(problem.knots_rad, row, problem.degrees).peaks()
        for order in (1, 2, 3):
            np.testing.assert_allclose(
                evaluation.peaks.by_order(order)[b], single.by_order(order), rtol=1e-12
            )
        velocity_ratio = single.velocity_rad_s.max() / 10.0
        acceleration_ratio = single.acceleration_rad_s2.max() / 500.0
        assert evaluation.check.velocity_ratio[b] == pytest.approx(velocity_ratio, rel=1e-12)
        assert evaluation.check.acceleration_ratio[b] == pytest.approx(
            acceleration_ratio, rel=1e-12
        )
        assert evaluation.check.feasible[b] == (max(velocity_ratio, acceleration_ratio) <= 1.0)
    assert 0 < evaluation.check.feasible.sum() < len(times)


def test_single_time_vector_and_spline(problem):
    times = [0.05, 0.0873, 0.0758, 0.05]
    evaluation = problem.evaluate(times)
    assert evaluation.total_time_s.shape == (1,)
    assert evaluation.total_time_s[0] == pytest.approx(0.2631, abs=1e-12)
    spline = problem.spline(times)
    np.testing.assert_allclose(spline.position(spline.breakpoints_s), problem.knots_rad, atol=1e-9)


def test_4_3_4_problem_on_the_three_segment_path():
    path = gate_path(PAPER_KEY_POINTS_MM[0], PAPER_KEY_POINTS_MM[-1], 50.0, with_mid_point=False)
    problem = SegmentTimeProblem(path.points_mm, KinematicLimits(10.0), degrees=(4, 3, 4))
    assert problem.n_segments == 3
    times = np.random.default_rng(32).uniform(0.05, 0.1, size=(8, 3))
    evaluation = problem.evaluate(times)
    for b, row in enumerate(times):
        single = fit_spline(problem.knots_rad, row, (4, 3, 4)).peaks()
        np.testing.assert_allclose(
            evaluation.peaks.velocity_rad_s[b], single.velocity_rad_s, rtol=1e-12
        )


# --- bad inputs ----------------------------------------------------------------------


def test_key_points_shape_must_match_degrees():
    with pytest.raises(DeltaOCPError, match=r"key_points_mm must have shape \(5, 3\)"):
        SegmentTimeProblem(np.array(PAPER_KEY_POINTS_MM)[:4], KinematicLimits(10.0))


def test_unreachable_key_point_is_named():
    points = np.array(PAPER_KEY_POINTS_MM)
    points[2] = (0.0, 0.0, 1500.0)
    with pytest.raises(UnreachablePointError, match=r"\[0\.0, 0\.0, 1500\.0\]"):
        SegmentTimeProblem(points, KinematicLimits(10.0))


def test_out_of_range_key_point_is_named():
    points = np.array(PAPER_KEY_POINTS_MM)
    points[2] = (-700.0, -700.0, 500.0)
    with pytest.raises(JointLimitError, match="outside the joint range"):
        SegmentTimeProblem(points, KinematicLimits(10.0))


@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        ((0.0, 0.1), "lower must be finite and > 0"),
        ((-0.1, 0.1), "lower must be finite and > 0"),
        ((0.1, 0.1), "upper must be finite and > lower"),
        ((0.05, math.inf), "upper must be finite and > lower"),
    ],
)
def test_bad_time_bounds(bounds, message):
    with pytest.raises(DeltaOCPError, match=message):
        SegmentTimeProblem(np.array(PAPER_KEY_POINTS_MM), KinematicLimits(10.0), bounds)


def test_limits_must_be_a_record():
    with pytest.raises(DeltaOCPError, match="limits must be a KinematicLimits"):
        SegmentTimeProblem(np.array(PAPER_KEY_POINTS_MM), 10.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "times",
    [np.full((2, 3), 0.1), np.array([0.1, 0.1, 0.0, 0.1]), np.array([[0.1, -0.1, 0.1, 0.1]])],
)
def test_bad_times_are_rejected(problem, times):
    with pytest.raises(DeltaOCPError, match="segment_times_s"):
        problem.evaluate(times)


def test_evaluate_without_the_joint_range_keeps_the_rates():
    from delta_ocp.problem import paper_problem

    # The paper task's third joint comes within 5 deg of -40 deg: the range is in play.
    problem = paper_problem(max_acceleration_rad_s2=400.0, time_bounds_s=(0.01, 0.1))
    times = np.random.default_rng(4).uniform(0.01, 0.1, size=(64, 4))
    full = problem.evaluate(times).check
    rates = problem.evaluate(times, joint_range=False).check
    for name in ("velocity_ratio", "acceleration_ratio"):
        assert np.array_equal(getattr(full, name), getattr(rates, name))
    expected = np.maximum(full.velocity_ratio, full.acceleration_ratio) - 1.0
    assert np.array_equal(rates.max_violation, expected)
    assert rates.joint_range_violation is None and full.joint_range_violation is not None
    assert np.any(full.max_violation > rates.max_violation)  # the range mattered somewhere


def test_evaluate_without_unlimited_peaks_gives_the_same_check():
    # Velocity limited only, then velocity and acceleration: the check is bit for bit the
    # same, the peaks without a limit are NaN and the limited ones unchanged.
    rng = np.random.default_rng(11)
    times = rng.uniform(0.01, 0.1, size=(300, 4))
    for acceleration in (None, 400.0):
        problem = paper_problem(max_acceleration_rad_s2=acceleration, time_bounds_s=(0.01, 0.1))
        limits = problem.limits
        full = problem.evaluate(times)
        lean = problem.evaluate(times, unlimited_peaks=False)
        for field in dataclasses.fields(full.check):
            a, b = getattr(full.check, field.name), getattr(lean.check, field.name)
            assert np.array_equal(a, b, equal_nan=True), field.name
        for order in (1, 2, 3):
            if order in limits.active_orders:
                assert np.array_equal(lean.peaks.by_order(order), full.peaks.by_order(order))
            else:
                assert np.all(np.isnan(lean.peaks.by_order(order)))
