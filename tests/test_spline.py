"""Joint splines against the paper's Eq. (11), evaluated as plain polynomials in tau,
against an independent local-time solve, and CasADi against NumPy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from delta_ocp import (
    PAPER_KEY_POINTS_MM,
    DegreeSequenceError,
    DeltaOCPError,
    build_coefficient_function,
    fit_spline,
    inverse_kinematics,
    solve_coefficients,
    spline_structure,
)

SEQUENCES = [(4, 3, 3, 4), (4, 3, 4), (3, 5, 3)]
SEEDS = range(10)


def seq_id(degrees) -> str:
    return "-".join(map(str, degrees))


def random_case(seed: int, degrees) -> tuple[np.ndarray, np.ndarray]:
    """Seeded knots (n + 1, 3) inside the joint range and times (n,) with ratios up to 25."""
    rng = np.random.default_rng(seed)
    n = len(degrees)
    knots = rng.uniform(math.radians(-40.0), math.radians(80.0), size=(n + 1, 3))
    times = rng.uniform(0.02, 0.5, size=n)
    return knots, times


def local_derivative(coeffs: np.ndarray, order: int, tau: float) -> np.ndarray:
    """d^order/dtau^order of sum_m coeffs[m] tau^m at tau, per joint (numpy.polynomial)."""
    return P.polyval(tau, P.polyder(coeffs, order, axis=0)) if order else P.polyval(tau, coeffs)


def scales(knots: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Natural size of |q^(r)|, r = 0, 1, 2: knot span / (shortest time)^r."""
    span = max(np.ptp(knots), 1e-3)
    return np.array([span, span / times.min(), span / times.min() ** 2])


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
@pytest.mark.parametrize("seed", SEEDS)
def test_local_coefficients_satisfy_eq_11(degrees, seed):
    # Eq. (11): knot positions from both sides, zero velocity and acceleration at the
    # ends, continuity of velocity and acceleration at interior knots.
    degrees = tuple(degrees)
    knots, times = random_case(seed, degrees)
    local = fit_spline(knots, times, degrees).local_coefficients()
    scale = scales(knots, times)
    assert [c.shape for c in local] == [(d + 1, 3) for d in degrees]
    n = len(degrees)
    for k in range(n):
        np.testing.assert_allclose(local_derivative(local[k], 0, 0.0), knots[k], atol=1e-9)
        np.testing.assert_allclose(
            local_derivative(local[k], 0, times[k]), knots[k + 1], rtol=0.0, atol=1e-9
        )
    for order in (1, 2):
        tol = 1e-9 * scale[order]
        np.testing.assert_allclose(local_derivative(local[0], order, 0.0), 0.0, atol=tol)
        np.testing.assert_allclose(local_derivative(local[-1], order, times[-1]), 0.0, atol=tol)
        for k in range(n - 1):
            left = local_derivative(local[k], order, times[k])
            right = local_derivative(local[k + 1], order, 0.0)
            np.testing.assert_allclose(left, right, rtol=0.0, atol=tol)


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
@pytest.mark.parametrize("seed", SEEDS)
def test_local_coefficients_equal_independent_local_time_solve(degrees, seed, reference_spline):
    degrees = tuple(degrees)
    knots, times = random_case(seed, degrees)
    local = fit_spline(knots, times, degrees).local_coefficients()
    expected = reference_spline(knots, times, degrees)
    for k, degree in enumerate(degrees):
        # Compare in normalised units (a_m t^m) so every power has the same scale.
        powers = times[k] ** np.arange(degree + 1.0)[:, None]
        normalised = expected[k] * powers
        np.testing.assert_allclose(
            local[k] * powers, normalised, rtol=0.0, atol=1e-10 * np.abs(normalised).max()
        )


@pytest.mark.parametrize("degrees", [*SEQUENCES, (3, 4, 4, 3), (5,)], ids=seq_id)
def test_batched_solve_equals_independent_solve_at_extreme_ratios(degrees, reference_spline):
    # Times log-uniform over [5 ms, 1 s] (neighbour ratios up to 200), a batch of 100.
    degrees = tuple(degrees)
    rng = np.random.default_rng(40 + len(degrees))
    n = len(degrees)
    times = np.exp(rng.uniform(math.log(0.005), 0.0, size=(100, n)))
    knots = rng.uniform(-0.7, 1.4, size=(n + 1, 3))
    batch = solve_coefficients(times, knots, degrees)
    for b in range(len(times)):
        local = reference_spline(knots, times[b], degrees)
        expected = [
            local[k] * (times[b, k] ** np.arange(d + 1.0))[:, None] for k, d in enumerate(degrees)
        ]
        scale = max(np.abs(c).max() for c in expected)
        for k, degree in enumerate(degrees):
            np.testing.assert_allclose(
                batch[b, k, : degree + 1], expected[k], rtol=0.0, atol=1e-9 * scale
            )


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
@pytest.mark.parametrize("seed", range(3))
def test_evaluate_equals_plain_polynomials(degrees, seed):
    degrees = tuple(degrees)
    knots, times = random_case(seed, degrees)
    spline = fit_spline(knots, times, degrees)
    local = spline.local_coefficients()
    breaks = np.concatenate([[0.0], np.cumsum(times)])
    rng = np.random.default_rng(100 + seed)
    for k in range(len(degrees)):
        tau = rng.uniform(0.0, times[k], size=50)
        for order in range(4):
            expected = np.stack([local_derivative(local[k], order, x) for x in tau])
            actual = spline.evaluate(breaks[k] + tau, order)
            scale = np.ptp(knots) / times.min() ** order
            np.testing.assert_allclose(actual, expected, rtol=0.0, atol=1e-9 * scale)


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
@pytest.mark.parametrize("seed", range(3))
def test_sorted_times_evaluate_to_the_bits_of_the_same_times_in_any_order(degrees, seed):
    # Times grouped by piece (sorted samples) are evaluated piece by piece; any other
    # order takes the gathered form. Both must give the same numbers, bit for bit,
    # breakpoints and a piece without samples included.
    spline = fit_spline(*random_case(seed, tuple(degrees)), tuple(degrees))
    breaks, rng = spline.breakpoints_s, np.random.default_rng(200 + seed)
    skipped = rng.integers(len(degrees))
    inside = [rng.uniform(breaks[k], breaks[k + 1], 40) for k in range(len(degrees))]
    sorted_s = np.sort(np.concatenate([*inside[:skipped], *inside[skipped + 1 :], breaks]))
    shuffled = rng.permutation(sorted_s)
    order_back = np.argsort(shuffled, kind="stable")
    for order in range(5):
        by_piece = spline.evaluate(sorted_s, order)
        gathered = spline.evaluate(shuffled, order)[order_back]
        np.testing.assert_array_equal(by_piece, gathered)
        assert by_piece.flags.c_contiguous


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
@pytest.mark.parametrize("seed", SEEDS)
def test_spline_hits_knots_and_starts_and_ends_at_rest(degrees, seed):
    degrees = tuple(degrees)
    knots, times = random_case(seed, degrees)
    spline = fit_spline(knots, times, degrees)
    np.testing.assert_allclose(spline.position(spline.breakpoints_s), knots, rtol=0.0, atol=1e-9)
    scale = scales(knots, times)
    ends = [0.0, spline.duration_s]
    np.testing.assert_allclose(spline.velocity(ends), 0.0, atol=1e-9 * scale[1])
    np.testing.assert_allclose(spline.acceleration(ends), 0.0, atol=1e-9 * scale[2])


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
def test_normalised_segments_join_with_c2(degrees):
    # Each segment's own polynomial at s = 1 against the next one at s = 0, in time units.
    degrees = tuple(degrees)
    knots, times = random_case(7, degrees)
    coefficients = fit_spline(knots, times, degrees).coefficients  # (n, D + 1, J)
    scale = scales(knots, times)
    for k in range(len(degrees) - 1):
        for order in range(3):
            left = P.polyval(1.0, P.polyder(coefficients[k], order, axis=0)) / times[k] ** order
            right = P.polyval(0.0, P.polyder(coefficients[k + 1], order, axis=0)) / (
                times[k + 1] ** order
            )
            np.testing.assert_allclose(left, right, rtol=0.0, atol=1e-9 * scale[order])


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
def test_casadi_coefficients_equal_numpy(degrees):
    degrees = tuple(degrees)
    function = build_coefficient_function(degrees)
    assert function.name() == "spline_coefficients"
    assert function.name_in() == ["segment_times_s", "knots_rad"]
    offsets = spline_structure(degrees).offsets
    rng = np.random.default_rng(5)
    n = len(degrees)
    times = rng.uniform(0.02, 0.5, size=(20, n))
    knots = rng.uniform(-0.7, 1.4, size=(n + 1, 3))
    batch = solve_coefficients(times, knots, degrees)  # (B, n, D + 1, J)
    for b in range(len(times)):
        stacked = np.array(function(times[b], knots))
        for k, degree in enumerate(degrees):
            segment = stacked[offsets[k] : offsets[k + 1]]
            np.testing.assert_allclose(
                segment, batch[b, k, : degree + 1], rtol=0.0, atol=1e-10 * np.abs(stacked).max()
            )
            # Zero padding above each segment's degree.
            assert np.all(batch[b, k, degree + 1 :] == 0.0)


def test_batch_solve_equals_one_at_a_time():
    knots, _ = random_case(0, (4, 3, 3, 4))
    times = np.random.default_rng(1).uniform(0.02, 0.5, size=(16, 4))
    batch = solve_coefficients(times, knots)
    for b in range(len(times)):
        np.testing.assert_allclose(
            batch[b], fit_spline(knots, times[b]).coefficients, rtol=1e-13, atol=1e-13
        )


def test_paper_section_3_2_example_is_a_smooth_two_second_motion(reference_spline):
    # t1 = ... = t4 = 0.5 s through Table 2's knots (Section 3.2, Figs. 6-8).
    knots = inverse_kinematics(np.array(PAPER_KEY_POINTS_MM))
    spline = fit_spline(knots, [0.5, 0.5, 0.5, 0.5])
    assert spline.duration_s == pytest.approx(2.0, abs=1e-15)
    np.testing.assert_allclose(spline.breakpoints_s, [0.0, 0.5, 1.0, 1.5, 2.0], atol=1e-15)
    np.testing.assert_allclose(spline.position(spline.breakpoints_s), knots, atol=1e-12)
    # Independent local-time solve of the same conditions.
    for mine, expected in zip(
        spline.local_coefficients(), reference_spline(knots, [0.5] * 4, (4, 3, 3, 4)), strict=True
    ):
        np.testing.assert_allclose(mine, expected, rtol=0.0, atol=1e-10)
    samples = spline.sample(4001)
    dt = samples["time_s"][1] - samples["time_s"][0]
    # Smooth: position, velocity and acceleration change by O(dt) between samples
    # (no jumps at the knots), and the motion starts and ends at rest.
    for key in ("position_rad", "velocity_rad_s", "acceleration_rad_s2"):
        steps = np.abs(np.diff(samples[key], axis=0))
        next_order = {"position_rad": "velocity_rad_s", "velocity_rad_s": "acceleration_rad_s2"}
        bound = (
            np.abs(samples[next_order[key]]).max() * dt * 1.01
            if key in next_order
            else np.abs(samples["jerk_rad_s3"]).max() * dt * 1.01
        )
        assert steps.max() <= bound
    for key in ("velocity_rad_s", "acceleration_rad_s2"):
        np.testing.assert_allclose(samples[key][[0, -1]], 0.0, atol=1e-12)
    # A 2 s move over at most 75 deg of joint travel is slow: well under 2 rad/s.
    assert np.abs(samples["velocity_rad_s"]).max() < 2.0


def test_spline_arrays_are_read_only():
    knots, times = random_case(0, (4, 3, 3, 4))
    spline = fit_spline(knots, times)
    for array in (spline.knots_rad, spline.segment_times_s, spline.coefficients):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0


# --- degree sequences and bad inputs --------------------------------------------------


@pytest.mark.parametrize(
    ("degrees", "unknowns"), [((4, 3, 3, 4), 18), ((4, 3, 4), 14), ((3, 5, 3), 14), ((5,), 6)]
)
def test_valid_degree_sequences_count_their_unknowns(degrees, unknowns):
    structure = spline_structure(degrees)
    assert structure.n_unknowns == unknowns == 4 * len(degrees) + 2


def test_too_many_unknowns_is_named():
    with pytest.raises(DegreeSequenceError, match=r"4-4-4-4 has 20 unknowns.*2 unknown\(s\) too"):
        spline_structure((4, 4, 4, 4))


def test_missing_conditions_are_named():
    with pytest.raises(DegreeSequenceError, match=r"4-3 has 9 unknowns.*1 condition\(s\) missing"):
        spline_structure((4, 3))


@pytest.mark.parametrize("degrees", [(), (0, 5, 5), ("a", 3), None])
def test_malformed_degree_sequences(degrees):
    with pytest.raises(DegreeSequenceError, match="degrees"):
        spline_structure(degrees)


def test_wrong_knot_shape_is_named():
    with pytest.raises(DeltaOCPError, match=r"knots_rad must have shape \(5, J\)"):
        fit_spline(np.zeros((4, 3)), [0.1] * 4)
    with pytest.raises(DeltaOCPError, match="knots_rad must have shape"):
        fit_spline(np.zeros(5), [0.1] * 4)
    with pytest.raises(DeltaOCPError, match="NaN or inf"):
        fit_spline(np.full((5, 3), np.nan), [0.1] * 4)


def test_wrong_time_shape_is_named():
    knots = np.zeros((5, 3))
    with pytest.raises(DeltaOCPError, match=r"segment_times_s must have shape \(4,\)"):
        fit_spline(knots, [0.1] * 3)
    with pytest.raises(DeltaOCPError, match="one time vector"):
        fit_spline(knots, np.full((2, 4), 0.1))


@pytest.mark.parametrize("bad", [0.0, -0.1, math.nan, math.inf])
def test_non_positive_times_are_named(bad):
    with pytest.raises(DeltaOCPError, match=r"segment_times_s\[2\] must be finite and > 0"):
        fit_spline(np.zeros((5, 3)), [0.1, 0.1, bad, 0.1])


def test_evaluation_outside_the_motion_is_rejected():
    spline = fit_spline(np.zeros((5, 3)), [0.1] * 4)
    with pytest.raises(DeltaOCPError, match="times_s must lie in"):
        spline.position([0.5])
    with pytest.raises(DeltaOCPError, match="times_s must lie in"):
        spline.position([-1e-3])
    with pytest.raises(DeltaOCPError, match="order must be"):
        spline.evaluate([0.1], order=5)
    with pytest.raises(DeltaOCPError, match="num must be"):
        spline.sample(1)


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
@pytest.mark.parametrize("seed", range(5))
def test_angle_range_is_exact_against_a_dense_sample(degrees, seed):
    knots, times = random_case(seed, degrees)
    spline = fit_spline(knots, times, degrees)
    low, high = spline.angle_range()
    # Dense sample of every segment, evaluated independently in local time with numpy.
    samples = np.concatenate(
        [
            P.polyval(np.linspace(0.0, t, 100_001), a).T
            for a, t in zip(spline.local_coefficients(), spline.segment_times_s, strict=True)
        ]
    )
    scale = np.max(np.abs(knots))
    assert np.all(low <= samples.min(axis=0) + 1e-12 * scale)
    assert np.all(high >= samples.max(axis=0) - 1e-12 * scale)
    assert np.allclose(low, samples.min(axis=0), rtol=0, atol=1e-9 * scale)
    assert np.allclose(high, samples.max(axis=0), rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("degrees", SEQUENCES, ids=seq_id)
def test_symbolic_condition_residual_vanishes_at_the_reference_spline(degrees, reference_spline):
    # The one symbolic construction (used by the NLP's equality rows and by
    # build_coefficient_function) against the independent local-time Eq. (11) solve:
    # normalised coefficients are c_m t^m, and there every condition row must be zero.
    import casadi as ca

    from delta_ocp.trajectory.spline_system import symbolic_condition_residual

    degrees = tuple(degrees)
    rng = np.random.default_rng(11)
    n = len(degrees)
    times = rng.uniform(0.02, 0.5, size=n)
    knots = rng.uniform(-0.7, 1.4, size=(n + 1, 3))
    local = reference_spline(knots, times, degrees)
    stacked = np.concatenate(
        [piece * times[k] ** np.arange(piece.shape[0])[:, None] for k, piece in enumerate(local)]
    )
    residual = symbolic_condition_residual(
        spline_structure(degrees), ca.DM(times), ca.DM(stacked), ca.DM(knots)
    )
    assert np.max(np.abs(np.array(ca.evalf(residual)))) <= 1e-10 * np.max(np.abs(stacked))
    # And a perturbed coefficient breaks it: the residual is not trivially zero.
    stacked[1, 0] += 1e-3
    residual = symbolic_condition_residual(
        spline_structure(degrees), ca.DM(times), ca.DM(stacked), ca.DM(knots)
    )
    assert np.max(np.abs(np.array(ca.evalf(residual)))) > 1e-4
