"""Kinematic limits and the exact check: hand cases, time scaling, the paper's Table 3."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as P

from delta_ocp import (
    PAPER_KEY_POINTS_MM,
    DeltaOCPError,
    KinematicLimits,
    check_limits,
    exact_peaks,
    fit_spline,
    inverse_kinematics,
    solve_coefficients,
    violation_ratios,
)

#: Best row of the paper's Table 3, s.
TABLE_3_BEST_S = (0.0500, 0.0873, 0.0758, 0.0500)


def minimum_jerk_peaks(duration_s: float):
    """Exact peaks of the 0 -> 1 rad rest-to-rest quintic (hand-derived in test_peaks)."""
    return fit_spline([[0.0], [1.0]], [duration_s], degrees=(5,)).peaks()


def batch_of(peaks):
    arrays = (peaks.velocity_rad_s, peaks.acceleration_rad_s2, peaks.jerk_rad_s3)
    return type(peaks)(*(a[None] for a in arrays))


# --- KinematicLimits ------------------------------------------------------------------


@pytest.mark.parametrize("bad", [0.0, -3.0, math.nan, math.inf, [1.0, -1.0, 1.0]])
@pytest.mark.parametrize(
    "field", ["max_velocity_rad_s", "max_acceleration_rad_s2", "max_jerk_rad_s3"]
)
def test_bad_limit_names_field_and_value(field, bad):
    kwargs = {"max_velocity_rad_s": 10.0, field: bad}
    with pytest.raises(DeltaOCPError, match=f"{field} must be finite and > 0"):
        KinematicLimits(**kwargs)


def test_velocity_limit_is_required():
    with pytest.raises(DeltaOCPError, match="max_velocity_rad_s is required"):
        KinematicLimits(None)


def test_scalar_and_per_joint_limits():
    limits = KinematicLimits(10.0, [100.0, 200.0, 300.0])
    np.testing.assert_array_equal(limits.max_velocity_rad_s, [10.0, 10.0, 10.0])
    np.testing.assert_array_equal(limits.by_order(2), [100.0, 200.0, 300.0])
    assert limits.by_order(3) is None
    assert limits.active_orders == (1, 2)
    with pytest.raises(ValueError, match="read-only"):
        limits.max_velocity_rad_s[0] = 1.0


# --- check_limits on a hand-derived case ---------------------------------------------


@pytest.mark.parametrize("duration_s", [0.1, 0.5])
def test_ratios_of_the_minimum_jerk_quintic(duration_s):
    t = duration_s
    v, a, j = 15.0 / (8.0 * t), 10.0 / (math.sqrt(3.0) * t**2), 60.0 / t**3
    peaks = batch_of(minimum_jerk_peaks(t))
    limits = KinematicLimits(2.0 * v, 4.0 * a, 0.5 * j, n_joints=1)
    check = check_limits(peaks, limits)
    assert check.velocity_ratio[0] == pytest.approx(0.5, rel=1e-12)
    assert check.acceleration_ratio[0] == pytest.approx(0.25, rel=1e-12)
    assert check.jerk_ratio[0] == pytest.approx(2.0, rel=1e-12)
    assert check.max_violation[0] == pytest.approx(1.0, rel=1e-12)
    assert not check.feasible[0]
    ratios = violation_ratios(peaks, limits)
    assert set(ratios) == {1, 2, 3}
    assert ratios[1][0, 0, 0] == pytest.approx(-0.5, rel=1e-12)


def test_unlimited_orders_are_nan_and_ignored():
    t = 0.2
    peaks = batch_of(minimum_jerk_peaks(t))
    limits = KinematicLimits(15.0 / (8.0 * t) * 1.01, n_joints=1)
    check = check_limits(peaks, limits)
    assert np.isnan(check.acceleration_ratio[0]) and np.isnan(check.jerk_ratio[0])
    assert check.max_violation[0] == pytest.approx(1.0 / 1.01 - 1.0, rel=1e-12)
    assert check.feasible[0]


def test_tolerance_accepts_a_small_relative_excess():
    t = 0.2
    peaks = batch_of(minimum_jerk_peaks(t))
    limits = KinematicLimits(15.0 / (8.0 * t) / (1.0 + 1e-6), n_joints=1)
    assert not check_limits(peaks, limits).feasible[0]
    assert check_limits(peaks, limits, tolerance=1e-5).feasible[0]


def test_feasible_means_every_ratio_at_most_one():
    knots = inverse_kinematics(np.array(PAPER_KEY_POINTS_MM))
    times = np.random.default_rng(21).uniform(0.05, 0.2, size=(200, 4))
    peaks = exact_peaks(solve_coefficients(times, knots), times)
    limits = KinematicLimits(10.0, 600.0, 40_000.0)
    check = check_limits(peaks, limits)
    assert 0 < check.feasible.sum() < len(times)  # the sweep straddles the limits
    ratios = np.stack([check.velocity_ratio, check.acceleration_ratio, check.jerk_ratio])
    np.testing.assert_array_equal(check.feasible, np.all(ratios <= 1.0, axis=0))
    np.testing.assert_allclose(check.max_violation, ratios.max(axis=0) - 1.0, rtol=0, atol=0)
    assert np.all(check.max_violation[check.feasible] <= 0.0)
    np.testing.assert_array_equal(
        check.velocity_ratio, (peaks.velocity_rad_s / 10.0).max(axis=(1, 2))
    )


# --- time scaling ---------------------------------------------------------------------


@settings(deadline=None, max_examples=60)
@given(
    times=st.lists(st.floats(min_value=0.02, max_value=0.5), min_size=4, max_size=4),
    scale=st.floats(min_value=0.1, max_value=10.0),
)
def test_time_scaling_scales_peaks_by_inverse_powers(times, scale):
    # A depends on ratios of times only, so scaling every t_k by lambda leaves the
    # normalised shape and divides the r-th derivative by lambda^r.
    knots = inverse_kinematics(np.array(PAPER_KEY_POINTS_MM))
    base = np.array([times])
    scaled = scale * base
    peaks = exact_peaks(solve_coefficients(base, knots), base)
    peaks_scaled = exact_peaks(solve_coefficients(scaled, knots), scaled)
    for order in (1, 2, 3):
        np.testing.assert_allclose(
            peaks_scaled.by_order(order) * scale**order, peaks.by_order(order), rtol=1e-9
        )
    limits = KinematicLimits(10.0, 500.0)
    np.testing.assert_allclose(
        check_limits(peaks_scaled, limits).velocity_ratio * scale,
        check_limits(peaks, limits).velocity_ratio,
        rtol=1e-9,
    )


# --- the paper's Table 3 -------------------------------------------------------------


def test_table_3_best_row_violates_10_rad_s(reference_spline):
    knots = inverse_kinematics(np.array(PAPER_KEY_POINTS_MM))
    times = np.array(TABLE_3_BEST_S)
    # Independent: the Eq. (11) solve in local time, sampled densely with numpy.polynomial.
    sampled_peak = 0.0
    for coeffs, duration in zip(reference_spline(knots, times, (4, 3, 3, 4)), times, strict=True):
        tau = np.linspace(0.0, duration, 200_001)
        velocity = P.polyval(tau, P.polyder(coeffs, 1, axis=0), tensor=True)
        sampled_peak = max(sampled_peak, float(np.abs(velocity).max()))
    assert sampled_peak > 10.0
    peaks = exact_peaks(solve_coefficients(times, knots), times[None])
    check = check_limits(peaks, KinematicLimits(10.0))
    assert check.velocity_ratio[0] > 1.0
    assert not check.feasible[0]
    assert check.velocity_ratio[0] * 10.0 == pytest.approx(sampled_peak, rel=1e-6)
    # The excess is small (about 0.1 %): the paper's optimum sits on the limit.
    assert 0.0 < check.max_violation[0] < 2e-3


def test_all_segments_at_0_1_s_is_feasible_at_10_rad_s():
    # The paper's 34.23 % saving is against t = 0.1 s per segment, which must be feasible.
    knots = inverse_kinematics(np.array(PAPER_KEY_POINTS_MM))
    times = np.full((1, 4), 0.1)
    peaks = exact_peaks(solve_coefficients(times, knots), times)
    check = check_limits(peaks, KinematicLimits(10.0))
    assert check.feasible[0]
    assert (0.4 - sum(TABLE_3_BEST_S)) / 0.4 == pytest.approx(0.3423, abs=5e-5)


def test_one_spline_peaks_are_checked_as_a_batch_of_one():
    t = 0.2
    peaks = minimum_jerk_peaks(t)  # (n, J) = (1, 1), no batch axis
    limits = KinematicLimits(1.0, 10.0, n_joints=1)
    unbatched, batched = check_limits(peaks, limits), check_limits(batch_of(peaks), limits)
    for name in ("velocity_ratio", "acceleration_ratio", "jerk_ratio", "max_violation"):
        assert getattr(unbatched, name).shape == (1,)
        np.testing.assert_array_equal(getattr(unbatched, name), getattr(batched, name))


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_bad_joint_count_is_named(bad):
    with pytest.raises(DeltaOCPError, match="n_joints must be an integer >= 1"):
        KinematicLimits(10.0, n_joints=bad)


def test_numpy_integer_joint_count_is_accepted():
    assert KinematicLimits(10.0, n_joints=np.int64(2)).max_velocity_rad_s.shape == (2,)
