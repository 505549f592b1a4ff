"""IPOPT on the segment-time problem: certified, optimal against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from delta_ocp import KinematicLimits, forward_kinematics
from delta_ocp.errors import DeltaOCPError
from delta_ocp.problem import SegmentTimeProblem, paper_problem
from delta_ocp.result import SolverStatus
from delta_ocp.solvers.segment_nlp.build import cached_segment_time_nlp
from delta_ocp.solvers.segment_nlp.solve import certify_by_scaling, solve_ipopt
from delta_ocp.trajectory.spline_system import solve_coefficients

CERTIFIED = 1e-9  # exact max_violation accepted as feasible
OPTIMALITY_S = 1e-6  # IPOPT's certified total may exceed an independent optimum by this

#: The paper's best Table 3 row (total 0.2631 s).
PAPER_BEST_S = np.array([0.05, 0.0873, 0.0758, 0.05])

LOW, HIGH = np.radians(-35.0), np.radians(75.0)  # inside the -40..80 deg joint range


def _assert_certified(problem, result):
    assert result.success, result.message
    assert result.status is SolverStatus.SUCCESS
    lower, upper = problem.time_bounds_s
    assert np.all(result.x >= lower) and np.all(result.x <= upper)
    check = problem.evaluate(result.x[None, :]).check
    assert check.max_violation[0] <= CERTIFIED
    assert result.fun == pytest.approx(float(np.sum(result.x)), abs=1e-15)


def _problem_from_angles(angles_rad, limits, bounds, degrees):
    points = forward_kinematics(np.asarray(angles_rad))
    return SegmentTimeProblem(points, limits, time_bounds_s=bounds, degrees=degrees)


def _sampled_peaks(problem, times, samples=2001):
    """Max |q^(r)| per (segment, joint) from dense samples of the polynomials, (3, n, J)."""
    coeffs = solve_coefficients(times[None, :], problem.knots_rad, problem.degrees)[0]
    s = np.linspace(0.0, 1.0, samples)
    out = np.zeros((3, problem.n_segments, coeffs.shape[-1]))
    for k, degree in enumerate(problem.degrees):
        for j in range(coeffs.shape[-1]):
            poly = np.polynomial.Polynomial(coeffs[k, : degree + 1, j])
            for r in (1, 2, 3):
                out[r - 1, k, j] = np.max(np.abs(poly.deriv(r)(s))) / times[k] ** r
    return out


def _slsqp_optimum(problem, n_starts=12, seed=0):
    """Best total over SLSQP multi-starts with dense-sample limit constraints (independent)."""
    lower, upper = problem.time_bounds_s
    limits = [problem.limits.by_order(r) for r in (1, 2, 3)]

    def constraint(times):
        peaks = _sampled_peaks(problem, np.asarray(times))
        rows = [
            1.0 - peaks[r - 1] / limits[r - 1][None, :]
            for r in (1, 2, 3)
            if limits[r - 1] is not None
        ]
        return np.concatenate([row.ravel() for row in rows])

    rng = np.random.default_rng(seed)
    starts = np.vstack(
        [
            np.full(problem.n_segments, upper),
            rng.uniform(lower, upper, (n_starts, problem.n_segments)),
        ]
    )
    best = np.inf
    for start in starts:
        res = minimize(
            np.sum,
            start,
            jac=lambda t: np.ones_like(t),
            method="SLSQP",
            bounds=[(lower, upper)] * problem.n_segments,
            constraints=[{"type": "ineq", "fun": constraint}],
            options={"ftol": 1e-13, "maxiter": 300},
        )
        if res.success and np.min(constraint(res.x)) >= -1e-9:
            best = min(best, float(np.sum(res.x)))
    return best


# --- analytic single-segment optimum -------------------------------------------------------

SINGLE_ANGLES = np.radians([[10.0, -5.0, 20.0], [40.0, 30.0, -10.0]])


@pytest.mark.parametrize(
    ("velocity", "acceleration", "jerk"),
    [(10.0, None, None), (10.0, 200.0, None), (3.0, 50.0, None), (10.0, None, 2000.0)],
)
def test_single_quintic_matches_minimum_jerk_formula(velocity, acceleration, jerk):
    problem = _problem_from_angles(
        SINGLE_ANGLES, KinematicLimits(velocity, acceleration, jerk), (0.01, 5.0), (5,)
    )
    delta = np.abs(np.diff(problem.knots_rad, axis=0))[0]
    # Minimum-jerk quintic: peak |q'| = 15/8 dq/T, |q''| = 10/sqrt(3) dq/T^2, |q'''| = 60 dq/T^3.
    candidates = [15.0 * delta / (8.0 * velocity)]
    if acceleration is not None:
        candidates.append(np.sqrt(10.0 * delta / (math.sqrt(3.0) * acceleration)))
    if jerk is not None:
        candidates.append(np.cbrt(60.0 * delta / jerk))
    expected = float(np.max(candidates))
    result = solve_ipopt(problem, n_random_starts=1)
    _assert_certified(problem, result)
    assert result.fun == pytest.approx(expected, rel=1e-9)


# --- the paper's setting -------------------------------------------------------------------


def test_paper_problem_certified_and_not_beaten_by_slsqp():
    problem = paper_problem()
    result = solve_ipopt(problem)
    _assert_certified(problem, result)
    # Both segments that carry no velocity peak of their own sit on the 0.05 s bound.
    assert result.x[0] == pytest.approx(0.05, abs=1e-12)
    assert result.x[3] == pytest.approx(0.05, abs=1e-12)
    # The paper's best row is 0.097 % too fast; scaling it to feasibility costs more.
    paper_scaled, scale, certified = certify_by_scaling(problem, PAPER_BEST_S)
    assert certified and scale > 1.0
    assert result.fun <= float(np.sum(paper_scaled))
    assert result.fun <= _slsqp_optimum(problem, n_starts=4) + OPTIMALITY_S


def test_paper_variants_certified_and_ordered():
    base = solve_ipopt(paper_problem())
    wide = solve_ipopt(paper_problem(time_bounds_s=(0.01, 0.1)))
    accel = solve_ipopt(paper_problem(max_acceleration_rad_s2=400.0))
    _assert_certified(paper_problem(time_bounds_s=(0.01, 0.1)), wide)
    _assert_certified(paper_problem(max_acceleration_rad_s2=400.0), accel)
    # A wider box cannot cost more; an extra limit cannot cost less.
    assert wide.fun <= base.fun + 1e-12
    assert accel.fun >= base.fun - 1e-12


def test_434_not_beaten_by_slsqp():
    problem = SegmentTimeProblem(
        paper_problem().key_points_mm[[0, 1, 3, 4]],
        KinematicLimits(10.0, 300.0),
        time_bounds_s=(0.02, 0.2),
        degrees=(4, 3, 4),
    )
    result = solve_ipopt(problem)
    _assert_certified(problem, result)
    reference = _slsqp_optimum(problem)
    assert np.isfinite(reference)
    assert result.fun <= reference + OPTIMALITY_S


# --- certificate ---------------------------------------------------------------------------


def test_scaling_divides_peaks_by_lambda_power():
    problem = paper_problem(max_acceleration_rad_s2=300.0, time_bounds_s=(0.01, 1.0))
    before = problem.evaluate(PAPER_BEST_S[None, :]).peaks
    scaled, scale, certified = certify_by_scaling(problem, PAPER_BEST_S)
    after = problem.evaluate(scaled[None, :]).peaks
    assert certified
    np.testing.assert_allclose(scaled, scale * PAPER_BEST_S, rtol=1e-15)
    for order in (1, 2, 3):
        np.testing.assert_allclose(
            after.by_order(order), before.by_order(order) / scale**order, rtol=1e-9
        )
    # Acceleration is the binding limit here: 392 rad/s^2 against 300 needs sqrt(392/300).
    assert scale == pytest.approx(math.sqrt(np.max(before.acceleration_rad_s2) / 300.0), rel=1e-9)


# --- seeded random problems ----------------------------------------------------------------

DEGREE_CHOICES = ((4, 3, 3, 4), (4, 3, 4), (3, 5, 3), (5,))


def _random_problem(rng):
    degrees = DEGREE_CHOICES[rng.integers(len(DEGREE_CHOICES))]
    while True:
        angles = rng.uniform(LOW, HIGH, size=(len(degrees) + 1, 3))
        velocity = rng.uniform(3.0, 15.0, size=3)
        acceleration = rng.uniform(100.0, 800.0, size=3) if rng.random() < 0.6 else None
        jerk = rng.uniform(5e3, 5e4) if rng.random() < 0.3 else None
        lower = rng.uniform(0.01, 0.08)
        bounds = (lower, lower + rng.uniform(0.05, 0.6))
        try:
            return _problem_from_angles(
                angles, KinematicLimits(velocity, acceleration, jerk), bounds, degrees
            )
        except DeltaOCPError:  # an unreachable or singular draw: draw again
            continue


@pytest.mark.parametrize("seed", range(24))
def test_random_problems_certified_or_infeasible(seed):
    rng = np.random.default_rng(seed)
    problem = _random_problem(rng)
    result = solve_ipopt(problem, n_random_starts=2, seed=seed)
    if result.success:
        _assert_certified(problem, result)
        # No start the checker certifies may beat the optimum.
        starts = result.history["start_s"]
        check = problem.evaluate(starts).check
        feasible_totals = starts.sum(axis=1)[check.max_violation <= CERTIFIED]
        assert np.all(result.fun <= feasible_totals + 1e-12)
    else:
        assert result.status is SolverStatus.INFEASIBLE
        # Uniformly slowest motion is infeasible too (otherwise it would be a certified answer).
        upper = np.full((1, problem.n_segments), problem.time_bounds_s[1])
        assert problem.evaluate(upper).check.max_violation[0] > CERTIFIED


@pytest.mark.parametrize("seed", range(6))
def test_random_problems_not_beaten_by_slsqp(seed):
    problem = _random_problem(np.random.default_rng(seed))
    result = solve_ipopt(problem, n_random_starts=2, seed=seed)
    reference = _slsqp_optimum(problem, n_starts=6, seed=seed)
    if result.success:
        assert result.fun <= reference + OPTIMALITY_S
    else:
        assert not np.isfinite(reference)


def test_impossible_problem_is_infeasible_without_exception():
    problem = paper_problem(time_bounds_s=(0.005, 0.01))
    result = solve_ipopt(problem)
    assert not result.success
    assert result.status is SolverStatus.INFEASIBLE
    assert result.message
    assert result.max_violation > 0.0


# --- API -----------------------------------------------------------------------------------


def test_solver_built_once_per_shape_and_silent(capfd):
    problem = paper_problem()
    solve_ipopt(problem, n_random_starts=0)
    capfd.readouterr()
    first = cached_segment_time_nlp(problem.degrees, problem.limits.active_orders, 3)
    result = solve_ipopt(paper_problem(max_velocity_rad_s=12.0), n_random_starts=0)
    assert cached_segment_time_nlp(problem.degrees, (1,), 3) is first
    assert result.info["built_now"] is False
    assert result.info["build_time_s"] > 0.0
    assert result.info["return_status"] in {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_caller_start_and_seed_reproducible():
    problem = paper_problem()
    one = solve_ipopt(problem, starts=PAPER_BEST_S, n_random_starts=2, seed=3)
    two = solve_ipopt(problem, starts=PAPER_BEST_S, n_random_starts=2, seed=3)
    _assert_certified(problem, one)
    np.testing.assert_array_equal(one.history["start_s"], two.history["start_s"])
    np.testing.assert_array_equal(one.history["start_s"][-1], PAPER_BEST_S)
    assert one.fun == two.fun
    assert one.info["n_starts"] == 4
    assert one.nit > 0 and one.nfev > 0


def test_bad_starts_shape_raises():
    with pytest.raises(ValueError, match="starts"):
        solve_ipopt(paper_problem(), starts=np.ones(3))


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("max_rounds", 0),
        ("max_rounds", -1),
        ("n_random_starts", -1),
        ("n_grid_intervals", 0),
        ("n_slot_layers", 0),
        ("tolerance", -1e-9),
        ("exchange_tolerance", float("nan")),
        ("max_rounds", 2.5),
    ],
)
def test_bad_options_raise_naming_the_option(option, value):
    from delta_ocp import DeltaOCPError, paper_problem

    with pytest.raises(DeltaOCPError, match=option):
        solve_ipopt(paper_problem(), **{option: value})
