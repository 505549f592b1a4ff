"""IPOPT on the segment-time problem: certified, optimal against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import independent_margins, independent_violation
from scipy.optimize import minimize

from delta_ocp import PAPER_KEY_POINTS_MM, KinematicLimits, forward_kinematics
from delta_ocp.errors import DeltaOCPError
from delta_ocp.problem import SegmentTimeProblem, paper_problem
from delta_ocp.result import SolverStatus
from delta_ocp.solvers.segment_nlp.build import cached_segment_time_nlp
from delta_ocp.solvers.segment_nlp.solve import certify_by_scaling, solve_ipopt
from delta_ocp.trajectory.spline_system import solve_coefficients

CERTIFIED = 1e-9  # exact max_violation accepted as feasible
INDEPENDENT = CERTIFIED + 1e-11  # the same, judged by the conftest checker (rounding apart)
RELATIVE = 1e-7  # IPOPT's optimum against an independent one where both are precise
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
    """Dense samples of the polynomials per (segment, joint): (max |q^(r)| for r = 1, 2, 3
    as (3, n, J), min angle (n, J), max angle (n, J))."""
    coeffs = solve_coefficients(times[None, :], problem.knots_rad, problem.degrees)[0]
    s = np.linspace(0.0, 1.0, samples)
    out = np.zeros((3, problem.n_segments, coeffs.shape[-1]))
    low, high = np.zeros(out.shape[1:]), np.zeros(out.shape[1:])
    for k, degree in enumerate(problem.degrees):
        for j in range(coeffs.shape[-1]):
            poly = np.polynomial.Polynomial(coeffs[k, : degree + 1, j])
            angles = poly(s)
            low[k, j], high[k, j] = np.min(angles), np.max(angles)
            for r in (1, 2, 3):
                out[r - 1, k, j] = np.max(np.abs(poly.deriv(r)(s))) / times[k] ** r
    return out, low, high


def _slsqp_optimum(problem, n_starts=12, seed=0):
    """Best total over SLSQP multi-starts with dense-sample limit constraints (independent)."""
    limits = [problem.limits.by_order(r) for r in (1, 2, 3)]
    angle_low, angle_high = problem.geometry.joint_limits_rad
    width = angle_high - angle_low

    def constraint(times):
        peaks, low, high = _sampled_peaks(problem, np.asarray(times))
        rows = [
            1.0 - peaks[r - 1] / limits[r - 1][None, :]
            for r in (1, 2, 3)
            if limits[r - 1] is not None
        ]
        rows += [(low - angle_low) / width, (angle_high - high) / width]  # joint range
        return np.concatenate([row.ravel() for row in rows])

    def accept(res):
        return res.success and np.min(constraint(res.x)) >= -1e-9

    return _slsqp_best(problem, n_starts, seed, constraint, accept, ftol=1e-13, maxiter=300)


def _slsqp_best(problem, n_random, seed, constraint, accept, *, ftol, maxiter):
    """Smallest total over SLSQP runs from the upper bounds and seeded random starts."""
    lower, upper = problem.time_bounds_s
    n = problem.n_segments
    rng = np.random.default_rng(seed)
    starts = np.vstack([np.full(n, upper), rng.uniform(lower, upper, (n_random, n))])
    best = np.inf
    for start in starts:
        res = minimize(
            np.sum,
            start,
            jac=lambda t: np.ones_like(t),
            method="SLSQP",
            bounds=[(lower, upper)] * n,
            constraints=[{"type": "ineq", "fun": constraint}],
            options={"ftol": ftol, "maxiter": maxiter},
        )
        if accept(res):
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


# --- a segment time on its bound at the optimum (the paper's key points without h4) ----------


def _paper_without_h4(degrees, bounds):
    points = np.array(PAPER_KEY_POINTS_MM)[[0, 1, 3, 4]]  # order h0 h1 h4 h2 h3: drop h4
    return SegmentTimeProblem(points, KinematicLimits(10.0), time_bounds_s=bounds, degrees=degrees)


def _slsqp_exact_optimum(problem, n_random=2, seed=0):
    """Best total over SLSQP starts with the conftest checker's exact margins as constraints.

    Independent of the package: local-time Eq. (11) coefficients and numpy.polynomial
    roots for every extreme; SLSQP keeps the active bounds itself.
    """
    lower, upper = problem.time_bounds_s

    def accept(res):
        inside = np.all((res.x >= lower) & (res.x <= upper))
        return inside and independent_violation(problem, res.x) <= INDEPENDENT

    def margins(times):
        return independent_margins(problem, times)

    return _slsqp_best(problem, n_random, seed, margins, accept, ftol=1e-15, maxiter=500)


@pytest.mark.parametrize(
    ("degrees", "bounds", "pinned"),
    [((4, 3, 4), (0.01, 0.15), 1), ((3, 5, 3), (0.01, 0.2), 1)],
)
def test_optimum_with_a_time_on_its_upper_bound(degrees, bounds, pinned):
    # Before the refine-to-tolerance loop: 4-3-4 returned the all-upper start (0.45 s)
    # and 3-5-3 was INFEASIBLE, on every seed (the scaled point left the box).
    problem = _paper_without_h4(degrees, bounds)
    result = solve_ipopt(problem)
    _assert_certified(problem, result)
    assert independent_violation(problem, result.x) <= INDEPENDENT
    assert result.x[pinned] == pytest.approx(bounds[1], abs=1e-12)
    reference = _slsqp_exact_optimum(problem)
    assert result.fun == pytest.approx(reference, rel=RELATIVE)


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


def test_scaling_holds_upper_bound_segments_and_stretches_the_rest():
    # A point whose middle time sits on its upper bound and whose last segment is 0.1 %
    # too short: the uniform scaling would push t_2 past 0.15 s, so only t_1 and t_3 may
    # stretch. The answer must stay in the box and pass the independent checker.
    problem = _paper_without_h4((4, 3, 4), (0.01, 0.15))
    times = np.array([0.0904, 0.15, 0.0419 * 0.999])
    assert independent_violation(problem, times) > 1e-6  # it needs repairing
    scaled, scale, certified = certify_by_scaling(problem, times)
    assert scale > 1.0 and times[1] * scale > 0.15  # the uniform scaling leaves the box
    assert certified
    assert scaled[1] == 0.15  # held at the bound
    assert np.all(scaled[[0, 2]] >= times[[0, 2]] * scale * (1.0 - 1e-15))
    assert np.all(scaled <= 0.15)
    assert independent_violation(problem, scaled) <= INDEPENDENT


def test_scaling_gives_up_when_every_segment_is_on_its_upper_bound():
    # At all-upper times nothing can stretch: the clipped branch may not certify an
    # infeasible point (10 rad/s is too fast a 0.1 s box for the paper's path).
    problem = paper_problem(max_velocity_rad_s=4.0)
    times = np.full(4, 0.1)
    assert independent_violation(problem, times) > 0.0
    returned, scale, certified = certify_by_scaling(problem, times)
    assert not certified and scale > 1.0
    np.testing.assert_array_equal(returned, times)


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
def test_random_problems_not_beaten_by_random_sampling(seed):
    rng = np.random.default_rng(seed)
    problem = _random_problem(rng)
    result = solve_ipopt(problem, n_random_starts=2, seed=seed)
    # 4000 time vectors drawn afresh (none of them a start of the solve): the exact
    # checker's best feasible one may not beat a certified answer, and if IPOPT
    # certifies nothing none of them may be feasible.
    lower, upper = problem.time_bounds_s
    samples = np.random.default_rng(seed + 1000).uniform(lower, upper, (4000, problem.n_segments))
    evaluation = problem.evaluate(samples)
    feasible_totals = evaluation.total_time_s[evaluation.check.max_violation <= CERTIFIED]
    if result.success:
        _assert_certified(problem, result)
        assert independent_violation(problem, result.x) <= INDEPENDENT
        assert np.all(result.fun <= feasible_totals + 1e-12)
    else:
        assert result.status in (SolverStatus.INFEASIBLE, SolverStatus.NOT_CERTIFIED)
        assert feasible_totals.size == 0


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


def test_velocity_limit_below_the_mean_rate_is_infeasible():
    # Mean value theorem: segment k moves |dq_k| in t_k <= upper, so somewhere its speed
    # is at least |dq_k| / upper. A limit half of the largest such rate leaves no time
    # vector in the box feasible, whatever the ratios between the times.
    upper = 0.1
    knots = paper_problem().knots_rad
    mean_rate = np.max(np.abs(np.diff(knots, axis=0))) / upper
    problem = paper_problem(max_velocity_rad_s=0.5 * mean_rate, time_bounds_s=(0.05, upper))
    result = solve_ipopt(problem)
    assert result.status is SolverStatus.INFEASIBLE
    # The verdict's judges, the old path's four starts (the last outcomes), all found the
    # relaxation infeasible; a start of the fast path may instead stop at its iteration cap.
    assert all(result.info["relaxation_infeasible"][-4:])
    assert not result.success and result.max_violation > 0.0
    # The least violating point is reported, inside the box.
    assert np.all((result.x >= 0.05) & (result.x <= upper))
    assert result.max_violation == pytest.approx(result.info["violation_before_scale"])


# --- API -----------------------------------------------------------------------------------


def test_solver_built_once_per_shape_and_silent(capfd):
    problem = paper_problem()
    solve_ipopt(problem, n_random_starts=0)
    capfd.readouterr()
    first = cached_segment_time_nlp(problem.degrees, problem.limits.active_orders, 3, 7, 1)
    result = solve_ipopt(paper_problem(max_velocity_rad_s=12.0), n_random_starts=0)
    assert cached_segment_time_nlp(problem.degrees, (1,), 3, 7, 1) is first
    # Reused, so this call spent nothing on building: not the earlier build's time.
    assert result.info["built_now"] is False
    assert result.info["nlp"] == "cached"
    assert result.info["build_time_s"] == 0.0
    assert result.info["return_status"] in {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_warm_solver_derivatives_equal_its_own_generation():
    # The warm solver is handed the cold solver's derivative functions; they must give
    # what the warm solver would have generated for itself, at any point.
    import casadi as ca

    from delta_ocp.solvers.segment_nlp.build import IPOPT_OPTIONS, WARM_START_OPTIONS

    nlp = cached_segment_time_nlp((4, 3, 3, 4), (1, 2), 3, 7, 1)
    own = ca.nlpsol(
        "own", "ipopt", nlp.warm_solver.oracle(), {**IPOPT_OPTIONS, **WARM_START_OPTIONS}
    )
    rng = np.random.default_rng(7)
    for name in ("nlp_grad_f", "nlp_jac_g", "nlp_hess_l"):
        shared, generated = nlp.warm_solver.get_function(name), own.get_function(name)
        args = [rng.normal(size=shared.size_in(i)) for i in range(shared.n_in())]
        for a, b in zip(shared.call(args), generated.call(args), strict=True):
            assert np.array_equal(a.sparsity().get_triplet(), b.sparsity().get_triplet())
            np.testing.assert_array_equal(np.asarray(a.nonzeros()), np.asarray(b.nonzeros()))


def test_first_build_reports_its_time():
    cached_segment_time_nlp.cache_clear()
    result = solve_ipopt(paper_problem(), n_random_starts=0)
    assert result.info["built_now"] is True and result.info["nlp"] == "built"
    assert result.info["build_time_s"] > 0.0


def test_caller_start_and_seed_reproducible():
    problem = paper_problem()
    one = solve_ipopt(problem, starts=PAPER_BEST_S, n_random_starts=2, seed=3)
    two = solve_ipopt(problem, starts=PAPER_BEST_S, n_random_starts=2, seed=3)
    _assert_certified(problem, one)
    np.testing.assert_array_equal(one.history["start_s"], two.history["start_s"])
    np.testing.assert_array_equal(one.history["start_s"][-1], PAPER_BEST_S)
    assert one.fun == two.fun
    assert one.info["n_starts"] == 5  # scaled, upper bounds, 2 random, the caller's
    assert one.nit > 0 and one.nfev > 0


#: The default starts' outcomes on varied task 33580 on a Zen 5 CPU, where the answer
#: was a certified start point 171 % above the optimum: restoration failures and one run
#: stopped at the iteration cap on a certified but slow point.
FAILED_AS_ON_33580 = ("Restoration_Failed",) * 4 + ("Maximum_Iterations_Exceeded",)


def _failing_first_runs(monkeypatch, problem, statuses) -> list:
    """Make IPOPT's first runs end as ``statuses`` say (Restoration_Failed: nothing
    certified; Maximum_Iterations_Exceeded: certified on the upper bounds, a slow point
    the checker passes); later runs are real. Returns the list of the starts run."""
    from dataclasses import replace

    import delta_ocp.solvers.segment_nlp.solve as nlp_solve

    upper = problem.upper_bounds_s
    upper_violation = float(problem.evaluate(upper[None]).check.max_violation[0])
    assert upper_violation <= CERTIFIED  # a slow motion: truly certified
    real, started = nlp_solve._run_start, []

    def run_start(problem, nlps, start_s, options):
        started.append(np.array(start_s, dtype=float))
        outcome = real(problem, nlps, start_s, options)
        if len(started) > len(statuses):
            return outcome
        status = statuses[len(started) - 1]
        certified = status == "Maximum_Iterations_Exceeded"
        best = nlp_solve.Candidate(upper, True, 1.0, upper_violation)
        if not certified:
            best = replace(outcome.best, certified=False, violation=1.0)
        return replace(outcome, best=best, return_status=status)

    monkeypatch.setattr(nlp_solve, "_run_start", run_start)
    return started


def test_the_fallback_starts_run_when_no_solved_run_certifies(monkeypatch):
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    default = solve_ipopt(problem, seed=3)
    assert default.info["fallback_starts"] == 0  # every start solves here
    started = _failing_first_runs(monkeypatch, problem, FAILED_AS_ON_33580)
    without = solve_ipopt(problem, seed=3, n_fallback_starts=0)
    assert without.success and len(started) == 5  # scaled, upper, 3 random
    assert without.info["return_status"] in {"start_point", "Maximum_Iterations_Exceeded"}
    assert without.fun > default.fun * (1.0 + RELATIVE)
    assert without.info["fallback_starts"] == 0
    started.clear()
    result = solve_ipopt(problem, seed=3)
    _assert_certified(problem, result)
    assert result.info["fallback_starts"] == 8 and len(started) == 13
    assert "8 random starts added" in result.message
    # Uniform in the box from their own stream (drawn here independently), run after the
    # five default starts, which keep their rows.
    expected = np.random.default_rng([3, 3]).uniform(0.01, 0.1, size=(8, 4))
    np.testing.assert_array_equal(np.array(started[5:]), expected)
    np.testing.assert_array_equal(result.history["start_s"][5:], expected)
    np.testing.assert_array_equal(result.history["start_s"][:5], default.history["start_s"])
    # The fallback reaches the default's optimum, which the first runs did not.
    assert result.fun == pytest.approx(default.fun, rel=1e-9)
    assert result.info["return_status"] in {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


def test_the_fallback_starts_wait_while_one_solved_run_certifies(monkeypatch):
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    started = _failing_first_runs(monkeypatch, problem, FAILED_AS_ON_33580[:4])
    result = solve_ipopt(problem, seed=3)  # the last random start solves
    assert result.info["fallback_starts"] == 0 and len(started) == 5
    _assert_certified(problem, result)


def test_the_fallback_starts_run_when_only_a_start_point_certifies(monkeypatch):
    # Every IPOPT run fails, the old path's four too (nothing certified by a run), but the
    # scaled start passes the checker: the task is feasible, so the fallback runs.
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    default = solve_ipopt(problem, seed=3)
    started = _failing_first_runs(monkeypatch, problem, ("Restoration_Failed",) * 9)
    result = solve_ipopt(problem, seed=3)
    assert len(started) == 5 + 4 + 8 and result.info["fallback_starts"] == 8
    _assert_certified(problem, result)
    assert result.fun == pytest.approx(default.fun, rel=1e-9)


def _capped_uncertified_first_runs(
    monkeypatch, n_capped: int, infeasible: bool, old_path_raises: bool = False
) -> list:
    """Make IPOPT's first ``n_capped`` runs end uncertified at the iteration cap (or, with
    ``infeasible``, reporting the relaxation infeasible) and no start point pass the
    checker, as on varied task 39543; later runs are real. With ``old_path_raises`` every
    start of the old path (first-order exchange) raises, as CasADi surfaces a failure,
    and is neither run nor counted. Returns the starts run."""
    from dataclasses import replace

    import delta_ocp.solvers.segment_nlp.solve as nlp_solve

    real, started = nlp_solve._run_start, []

    def run_start(problem, nlps, start_s, options):
        if old_path_raises and not options.slot_correction:
            raise RuntimeError("a CasADi failure of the old path")
        started.append(np.array(start_s, dtype=float))
        outcome = real(problem, nlps, start_s, options)
        if len(started) > n_capped:
            return outcome
        status = "Infeasible_Problem_Detected" if infeasible else "Maximum_Iterations_Exceeded"
        best = replace(outcome.best, certified=False, violation=1.0)
        return replace(outcome, best=best, return_status=status, relaxation_infeasible=infeasible)

    monkeypatch.setattr(nlp_solve, "_run_start", run_start)
    monkeypatch.setattr(nlp_solve, "_start_point_outcomes", lambda *args: [])
    return started


def test_the_fallback_starts_run_when_nothing_certifies_and_a_run_was_capped(monkeypatch):
    # Every run of both paths stops at the iteration cap and no start point certifies:
    # the task is not shown infeasible, so the eight fallback starts run and reach the
    # optimum the real default reaches (varied task 39543 was NOT_CERTIFIED so).
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    default = solve_ipopt(problem, seed=3)
    started = _capped_uncertified_first_runs(monkeypatch, 5 + 4, infeasible=False)
    without = solve_ipopt(problem, seed=3, n_fallback_starts=0)
    assert without.status is SolverStatus.NOT_CERTIFIED and len(started) == 5 + 4
    started.clear()
    result = solve_ipopt(problem, seed=3)
    assert len(started) == 5 + 4 + 8 and result.info["fallback_starts"] == 8
    _assert_certified(problem, result)
    assert result.fun == pytest.approx(default.fun, rel=1e-9)
    expected = np.random.default_rng([3, 3]).uniform(0.01, 0.1, size=(8, 4))
    np.testing.assert_array_equal(np.array(started[9:]), expected)


def test_no_fallback_starts_when_every_judge_reports_the_relaxation_infeasible(monkeypatch):
    # The same task with every run of both paths reporting its relaxation infeasible: the
    # verdict is INFEASIBLE from the old path's four judges, and no start is added.
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    started = _capped_uncertified_first_runs(monkeypatch, 5 + 4, infeasible=True)
    result = solve_ipopt(problem, seed=3)
    assert result.status is SolverStatus.INFEASIBLE
    assert len(started) == 5 + 4 and result.info["fallback_starts"] == 0


def test_no_infeasible_verdict_when_every_judge_raised(monkeypatch):
    # The old path's four starts judge INFEASIBLE; here all four raise, so no judge is
    # left. "Every judge reported its relaxation infeasible" must not hold vacuously:
    # the answer is NOT_CERTIFIED, and with the fallback starts the real optimum.
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    default = solve_ipopt(problem, seed=3)
    started = _capped_uncertified_first_runs(monkeypatch, 5, True, old_path_raises=True)
    without = solve_ipopt(problem, seed=3, n_fallback_starts=0)
    assert without.status is SolverStatus.NOT_CERTIFIED, without.message
    assert len(without.info["errors"]) == 4 and without.info["fallback_starts"] == 0
    assert "4 starts raised, first: a CasADi failure" in without.message
    started.clear()
    result = solve_ipopt(problem, seed=3)
    assert len(started) == 5 + 8 and result.info["fallback_starts"] == 8
    _assert_certified(problem, result)
    assert result.fun == pytest.approx(default.fun, rel=1e-9)


def test_no_fallback_starts_where_nothing_certifies():
    # An infeasible task: the old path runs (its four starts judge the verdict), as
    # before; more starts could not certify anything.
    problem = paper_problem(time_bounds_s=(0.01, 0.03))  # every point violates the limits
    result = solve_ipopt(problem, seed=3)
    assert result.status is SolverStatus.INFEASIBLE
    # No scaled shape certifies here, so: the upper bounds, 3 random, the old path's 4.
    assert result.info["fallback_starts"] == 0 and result.info["n_starts"] == 4 + 4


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
        ("tolerance", float("nan")),
        ("tolerance", float("inf")),
        ("tolerance", "1e-9"),
        ("max_rounds", 2.5),
        ("max_rounds", True),
        ("max_rounds", 201),
        ("n_grid_intervals", 201),
        ("n_slot_layers", 101),
        ("n_random_starts", 1.0),
        ("n_fallback_starts", -1),
        ("n_fallback_starts", 10_001),
        ("include_upper_start", "no"),
        ("include_upper_start", 1),
        ("seed", -1),
        ("seed", 1.5),
    ],
)
def test_bad_options_raise_naming_the_option(option, value):
    from delta_ocp import DeltaOCPError, paper_problem

    with pytest.raises(DeltaOCPError, match=f"{option} .*{value!r}"[:60]) as caught:
        solve_ipopt(paper_problem(), **{option: value})
    assert "\n" not in str(caught.value)  # one line
