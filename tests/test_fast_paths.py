"""The fast condensed solve and exact peak check against slow, independent references."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from delta_ocp.check.peaks import exact_peaks
from delta_ocp.errors import DegreeSequenceError
from delta_ocp.trajectory.spline_system import solve_coefficients

#: Where the two free coefficients sit decides the sweep: both in one segment (3-5-3,
#: the first 5-3-3-3, the last 3-3-5 with no backward segment, a single quintic), or
#: apart at the ends (4-...-4, long or short) or inside (3-4-4-3).
SEQUENCES = [
    (4, 3, 3, 4), (4, 3, 4), (3, 5, 3), (5,), (5, 3, 3, 3), (3, 3, 5), (3, 4, 4, 3),
    (4, *(3,) * 6, 4),
]  # fmt: skip


def _wide_times(rng, batch, n):
    # Log-uniform on [0.01, 1] s: ratios between neighbouring segments up to 100.
    return np.exp(rng.uniform(np.log(0.01), 0.0, (batch, n)))


@pytest.mark.parametrize("batch", [1, 400])
@pytest.mark.parametrize("degrees", SEQUENCES)
def test_condensed_solve_matches_lu(degrees, batch):
    rng = np.random.default_rng(20240601)
    n = len(degrees)
    knots = rng.uniform(-1.5, 1.5, (n + 1, 3))
    knots[:, 2] = knots[0, 2]  # a joint that stays put: zero rises, signed zeros
    times = _wide_times(rng, batch, n)
    lu = solve_coefficients(times, knots, degrees, method="lu")
    fast = solve_coefficients(times, knots, degrees, method="condensed")
    default = solve_coefficients(times, knots, degrees)
    scale = np.max(np.abs(lu), axis=(1, 2, 3), keepdims=True)
    assert np.max(np.abs(fast - lu) / scale) < 1e-10
    np.testing.assert_array_equal(default, fast)


def test_condensed_solve_meets_the_conditions_of_the_paper_case():
    # Hand-checkable: positions at both ends of every segment, zero end velocity and
    # acceleration, C2 at interior knots, in physical time.
    knots = np.array([[0.0, 0.1, -0.2], [0.3, 0.2, 0.1], [0.5, -0.1, 0.4], [0.2, 0.0, 0.3]])
    knots = np.vstack([knots, [[0.1, 0.05, -0.1]]])
    times = np.array([0.05, 0.0873, 0.0758, 0.05])
    coeffs = solve_coefficients(times, knots, method="condensed")[0]  # (n, D+1, J)
    powers = np.arange(coeffs.shape[1])
    for k in range(4):
        np.testing.assert_allclose(coeffs[k, 0], knots[k], atol=1e-13)
        np.testing.assert_allclose(coeffs[k].sum(axis=0), knots[k + 1], atol=1e-13)
    velocity = lambda k, s: (powers * s ** np.maximum(powers - 1, 0)) @ coeffs[k] / times[k]  # noqa: E731
    accel = lambda k, s: (  # noqa: E731
        (powers * (powers - 1) * s ** np.maximum(powers - 2, 0)) @ coeffs[k] / times[k] ** 2
    )
    for fn in (velocity, accel):
        np.testing.assert_allclose(fn(0, 0.0), 0.0, atol=1e-10)
        np.testing.assert_allclose(fn(3, 1.0), 0.0, atol=1e-10)
        for k in range(3):
            np.testing.assert_allclose(fn(k, 1.0), fn(k + 1, 0.0), rtol=1e-11, atol=1e-9)


def test_degree_below_three_is_rejected_for_every_method():
    # A quadratic segment cannot meet its C2 start state and its end position, so such a
    # sequence is singular and never reaches either solver (LU would be the fallback).
    knots = np.zeros((3, 3))
    times = np.full((5, 2), 0.05)
    for method in ("auto", "condensed", "lu"):
        with pytest.raises(DegreeSequenceError, match="singular"):
            solve_coefficients(times, knots, (2, 6), method=method)
    with pytest.raises(ValueError, match="method"):
        solve_coefficients(times, np.zeros((5, 3)), method="qr")


def _reference_peaks(coefficients, times):
    """Slow and plain: per polynomial, numpy Polynomial derivative roots and end points."""
    batch, n, _, joints = coefficients.shape
    out = np.zeros((3, batch, n, joints))
    for b in range(batch):
        for k in range(n):
            for j in range(joints):
                poly = Polynomial(coefficients[b, k, :, j])
                for r in (1, 2, 3):
                    p = poly.deriv(r)
                    roots = p.deriv().roots() if p.degree() >= 1 else np.array([])
                    real = roots.real[(np.abs(roots.imag) <= 1e-9) & (roots.real >= 0)]
                    candidates = np.concatenate([[0.0, 1.0], real[real <= 1.0]])
                    out[r - 1, b, k, j] = np.max(np.abs(p(candidates))) / times[b, k] ** r
    return out


@pytest.mark.parametrize("degrees", SEQUENCES)
def test_fast_peaks_match_reference_and_dense_sampling(degrees):
    rng = np.random.default_rng(77)
    n = len(degrees)
    knots = rng.uniform(-1.5, 1.5, (n + 1, 3))
    times = _wide_times(rng, 30, n)
    coefficients = solve_coefficients(times, knots, degrees)
    peaks = exact_peaks(coefficients, times)
    reference = _reference_peaks(coefficients, times)
    s = np.linspace(0.0, 1.0, 100_001)
    for r in (1, 2, 3):
        fast = peaks.by_order(r)
        assert fast.shape == (30, n, 3)
        np.testing.assert_allclose(fast, reference[r - 1], rtol=1e-12, atol=0.0)
        # Never below a dense sample (up to rounding of the sampled values themselves).
        for b in range(0, 30, 7):
            for k in range(n):
                p = Polynomial(coefficients[b, k, :, 0]).deriv(r)
                sampled = np.max(np.abs(p(s))) / times[b, k] ** r
                assert peaks.by_order(r)[b, k, 0] >= sampled * (1.0 - 1e-12)


def test_fast_peaks_handle_degenerate_polynomials():
    # Double roots, vanishing leading coefficients, constants: against the reference.
    coefficients = np.zeros((1, 4, 5, 3))
    coefficients[0, 0, :, 0] = [0.0, 0.0, 0.0, 0.0, 1.0]  # s^4: p'' has a double root at 0
    coefficients[0, 1, :, 0] = [1.0, 2.0, 0.0, 0.0, 0.0]  # a line: all derivatives but one 0
    coefficients[0, 2, :, 0] = [0.0, 0.0, 1.0, -1.0, 0.25]  # p'' = 2 - 6 s + 3 s^2
    coefficients[0, 3, :, 0] = [0.0, 0.0, 0.0, 1.0, -0.75]  # interior jerk / accel roots
    coefficients[0, :, :, 1] = np.random.default_rng(5).normal(size=(4, 5))
    times = np.array([[0.1, 0.2, 0.3, 0.4]])
    peaks = exact_peaks(coefficients, times)
    reference = _reference_peaks(coefficients, times)
    for r in (1, 2, 3):
        np.testing.assert_allclose(peaks.by_order(r), reference[r - 1], rtol=1e-12, atol=1e-300)
    assert np.all(np.isfinite(peaks.velocity_rad_s))
