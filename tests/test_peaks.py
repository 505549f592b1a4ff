"""Exact peaks against dense sampling and the hand-derived minimum-jerk profile."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from delta_ocp import (
    PAPER_KEY_POINTS_MM,
    exact_peaks,
    fit_spline,
    inverse_kinematics,
    solve_coefficients,
)
from delta_ocp.trajectory.polynomial import polynomial_abs_max

SEQUENCES = [(4, 3, 3, 4), (4, 3, 4), (3, 5, 3)]
DENSE = 100_000  # samples per segment


def seq_id(degrees) -> str:
    return "-".join(map(str, degrees))


def dense_peaks(coefficients: np.ndarray, times: np.ndarray, dense_max, num: int) -> np.ndarray:
    """Sampled max |q^(r)|, r = 1, 2, 3, shape (3, n, J), of one spline's (n, D + 1, J)."""
    n, _, joints = coefficients.shape
    out = np.empty((3, n, joints))
    for order in (1, 2, 3):
        for k in range(n):
            out[order - 1, k] = dense_max(coefficients[k], order, num) / times[k] ** order
    return out


def assert_exact_bounds_dense(exact: np.ndarray, sampled: np.ndarray, rel: float) -> None:
    # Never below the sample (up to rounding), and no more than `rel` above it.
    floor = 1e-12 * np.max(exact, axis=(1, 2), keepdims=True)
    assert np.all(sampled <= exact * (1.0 + 1e-12) + floor), "exact peak below a sample"
    gap = (exact - sampled) / np.maximum(exact, floor)
    assert np.max(gap) <= rel, f"exact peak exceeds dense sample by {np.max(gap):.3g} (rel)"


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
def test_exact_peaks_match_dense_sampling(degrees, dense_max):
    rng = np.random.default_rng(sum(degrees) * 1000 + len(degrees))
    n = len(degrees)
    batch = 20
    # Times spanning a 50x range, knots anywhere in the joint range.
    times = rng.uniform(0.01, 0.5, size=(batch, n))
    knots = rng.uniform(math.radians(-40.0), math.radians(80.0), size=(n + 1, 3))
    coefficients = solve_coefficients(times, knots, degrees)
    peaks = exact_peaks(coefficients, times)
    assert peaks.velocity_rad_s.shape == (batch, n, 3)
    for b in range(batch):
        exact = np.stack([peaks.by_order(r)[b] for r in (1, 2, 3)])
        sampled = dense_peaks(coefficients[b], times[b], dense_max, DENSE)
        assert_exact_bounds_dense(exact, sampled, rel=1e-6)


def test_exact_peaks_match_dense_sampling_on_the_paper_knots(dense_max):
    knots = inverse_kinematics(np.array(PAPER_KEY_POINTS_MM))
    times = np.array([[0.05, 0.0873, 0.0758, 0.05], [0.5, 0.5, 0.5, 0.5], [0.1, 0.1, 0.1, 0.1]])
    coefficients = solve_coefficients(times, knots)
    peaks = exact_peaks(coefficients, times)
    for b in range(len(times)):
        exact = np.stack([peaks.by_order(r)[b] for r in (1, 2, 3)])
        sampled = dense_peaks(coefficients[b], times[b], dense_max, DENSE)
        assert_exact_bounds_dense(exact, sampled, rel=1e-6)


@settings(deadline=None, max_examples=40)
@given(
    degrees=st.sampled_from(SEQUENCES),
    seed=st.integers(min_value=0, max_value=2**32 - 1),
    spread=st.floats(min_value=1.0, max_value=100.0),
)
def test_exact_peaks_never_below_a_sample_property(degrees, seed, spread, dense_max):
    rng = np.random.default_rng(seed)
    n = len(degrees)
    times = 0.01 * np.exp(rng.uniform(0.0, math.log(spread), size=(1, n)))
    knots = rng.uniform(-1.0, 1.0, size=(n + 1, 2))
    coefficients = solve_coefficients(times, knots, degrees)
    peaks = exact_peaks(coefficients, times)
    exact = np.stack([peaks.by_order(r)[0] for r in (1, 2, 3)])
    sampled = dense_peaks(coefficients[0], times[0], dense_max, 2001)
    floor = 1e-12 * np.max(exact, axis=(1, 2), keepdims=True)
    assert np.all(sampled <= exact * (1.0 + 1e-12) + floor)


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
def test_exact_peaks_never_below_a_sample_on_many_time_vectors(degrees, dense_max):
    # A wide seeded sweep (coarser sampling, one vectorised pass) for missed roots.
    rng = np.random.default_rng(77 + len(degrees))
    n = len(degrees)
    times = np.exp(rng.uniform(math.log(0.005), math.log(1.0), size=(400, n)))
    knots = rng.uniform(-1.0, 1.5, size=(n + 1, 3))
    coefficients = solve_coefficients(times, knots, degrees)  # (B, n, D + 1, J)
    peaks = exact_peaks(coefficients, times)
    powers_first = np.moveaxis(coefficients, 2, 0).reshape(coefficients.shape[2], -1)
    for order in (1, 2, 3):
        sampled = dense_max(powers_first, order, 1001).reshape(times.shape + (3,))
        sampled = sampled / times[:, :, None] ** order
        exact = peaks.by_order(order)
        floor = 1e-12 * np.max(exact, axis=(1, 2), keepdims=True)
        assert np.all(sampled <= exact * (1.0 + 1e-12) + floor)
        # A 1001-point grid is within (h/2)^2 |p''| / 2 of an interior maximum.
        assert np.all(exact <= sampled * (1.0 + 1e-3) + floor)


@pytest.mark.parametrize("duration_s", [0.05, 0.3, 1.0, 2.5])
def test_minimum_jerk_quintic_peaks(duration_s):
    # A single quintic from 0 to 1 rad at rest at both ends: q = 10 s^3 - 15 s^4 + 6 s^5
    # (s = t/T), the unique quintic with these six conditions. By hand:
    #   q'   = 30 s^2 (1 - s)^2 / T            -> max at s = 1/2:  15 / (8 T)
    #   q''  = 60 s (1 - s)(1 - 2 s) / T^2     -> max at s = (1 - 1/sqrt 3)/2: 10 / (sqrt 3 T^2)
    #   q''' = 60 (1 - 6 s + 6 s^2) / T^3      -> max |.| at s = 0, 1:  60 / T^3
    spline = fit_spline([[0.0], [1.0]], [duration_s], degrees=(5,))
    np.testing.assert_allclose(
        spline.coefficients[0, :, 0], [0.0, 0.0, 0.0, 10.0, -15.0, 6.0], atol=1e-12
    )
    peaks = spline.peaks()
    assert peaks.velocity_rad_s.shape == (1, 1)
    t = duration_s
    assert peaks.velocity_rad_s[0, 0] == pytest.approx(15.0 / (8.0 * t), rel=1e-12)
    assert peaks.acceleration_rad_s2[0, 0] == pytest.approx(
        10.0 / (math.sqrt(3.0) * t**2), rel=1e-12
    )
    assert peaks.jerk_rad_s3[0, 0] == pytest.approx(60.0 / t**3, rel=1e-12)


def test_joint_that_does_not_move_has_zero_peaks():
    knots = np.zeros((5, 2))
    knots[:, 1] = [0.0, 0.2, 0.5, 0.4, 0.1]
    peaks = fit_spline(knots, [0.1, 0.2, 0.15, 0.1]).peaks()
    for order in (1, 2, 3):
        np.testing.assert_array_equal(peaks.by_order(order)[:, 0], 0.0)
        assert np.all(peaks.by_order(order)[:, 1] > 0.0)


@pytest.mark.parametrize(
    ("coeffs", "expected"),
    [
        # (s - 1/2)^2 = 1/4 - s + s^2: touches 0 at a double root; max at the ends.
        ([0.25, -1.0, 1.0], 0.25),
        # 4 s (1 - s) - vertex inside: max 1 at s = 1/2.
        ([0.0, 4.0, -4.0], 1.0),
        # -(s - 0.3)^3: derivative has a double root at 0.3; max |.| at s = 1: 0.343.
        ([0.027, -0.27, 0.9, -1.0], 0.343),
        # Degree 5 with the top coefficients zero (padding): 1 - 2 s, max 1 at s = 0.
        ([1.0, -2.0, 0.0, 0.0, 0.0, 0.0], 1.0),
        # Constant.
        ([-3.0], 3.0),
        # s^4 - s^2 on [0, 1]: interior minimum -1/4 at s = 1/sqrt 2.
        ([0.0, 0.0, -1.0, 0.0, 1.0], 0.25),
    ],
)
def test_polynomial_abs_max_hand_cases(coeffs, expected):
    assert polynomial_abs_max(np.array(coeffs)) == pytest.approx(expected, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
@pytest.mark.parametrize("orders", [(1,), (2,), (3,), (1, 2), (1, 3), (2, 3)])
def test_a_subset_of_orders_gives_those_peaks_bit_for_bit_and_nan_elsewhere(degrees, orders):
    rng = np.random.default_rng(len(degrees))
    knots = np.radians(rng.uniform(-30.0, 60.0, size=(len(degrees) + 1, 3)))
    times = rng.uniform(0.02, 0.3, size=(50, len(degrees)))
    coefficients = solve_coefficients(times, knots, degrees)
    every = exact_peaks(coefficients, times)
    some = exact_peaks(coefficients, times, orders)
    for order in (1, 2, 3):
        if order in orders:
            assert np.array_equal(some.by_order(order), every.by_order(order))
        else:
            assert np.all(np.isnan(some.by_order(order)))
