"""The peak SQP: its rows against the checkers, its gradients against finite differences,
its QP against hand-derived and KKT-checked answers, its optima against IPOPT's."""

from __future__ import annotations

import csv
import os
from dataclasses import replace

import numpy as np
import pytest
from conftest import independent_violation
from test_solver_comparison import random_problem
from test_sqp_random_tasks import STRONG_SQP, matched_reference

import delta_ocp as dk
from delta_ocp.problem import paper_problem
from delta_ocp.solvers.peak_sqp.local import _steady_rows, run_local_sqp, run_lockstep
from delta_ocp.solvers.peak_sqp.qp import solve_dense_qp
from delta_ocp.solvers.peak_sqp.reduction import RANGE_KEEP, PeakModel
from delta_ocp.solvers.registry import solve, solver_spec
from delta_ocp.solvers.segment_nlp.solve import solve_ipopt

RESULTS = os.path.join(os.path.dirname(__file__), "..", "results", "paper", "runs.csv")
PAPER_CASES = {
    "paper-v10_t0.05": {},
    "paper-v10_t0.01": {"time_bounds_s": (0.01, 0.1)},
    "paper-v10_a400_t0.05": {"max_acceleration_rad_s2": 400.0},
    "paper-v10_a400_t0.01": {"max_acceleration_rad_s2": 400.0, "time_bounds_s": (0.01, 0.1)},
}


def _problems():
    """The paper's a400 case and random tasks with velocity, acceleration and jerk limits."""
    rng = np.random.default_rng(7)
    problems = [paper_problem(max_acceleration_rad_s2=400.0)]
    problems += [random_problem(rng) for _ in range(4)]
    jerk = dk.KinematicLimits(10.0, 400.0, 40_000.0)
    problems.append(dk.SegmentTimeProblem(paper_problem().key_points_mm, jerk))
    three_segments = np.delete(paper_problem().key_points_mm, 3, axis=0)
    problems.append(dk.SegmentTimeProblem(three_segments, jerk, degrees=(3, 5, 3)))
    return problems


def _random_times(problem, rng, count):
    lower, upper = problem.time_bounds_s
    return rng.uniform(lower, upper, size=(count, problem.n_segments))


@pytest.mark.parametrize("index", range(7))
def test_row_maxima_are_the_checkers_peaks(index):
    problem = _problems()[index]
    model = PeakModel(problem)
    rng = np.random.default_rng(index)
    for times in _random_times(problem, rng, 20):
        point = model.linearise(times)
        evaluation = problem.evaluate(times[None])
        # Per order: the largest row + 1 is the checker's peak ratio.
        for order in problem.limits.active_orders:
            rows = point.values[point.block_rows(order)]
            ratio = getattr(evaluation.check, _RATIO[order])[0]
            assert np.max(rows) + 1.0 == pytest.approx(ratio, rel=1e-11)
        # Overall: every row is a valid lower bound of the independent checker's max
        # violation, and equals it wherever it matters (above the keep thresholds).
        expected = independent_violation(problem, times)
        assert point.max_violation <= expected + 1e-11
        if expected > RANGE_KEEP:
            assert point.max_violation == pytest.approx(expected, rel=1e-9, abs=1e-11)


_RATIO = {1: "velocity_ratio", 2: "acceleration_ratio", 3: "jerk_ratio"}


def _peak_value(problem, times, order, segment, joint):
    peaks = problem.evaluate(times[None]).peaks.by_order(order)[0]
    return peaks[segment, joint] / problem.limits.by_order(order)[joint] - 1.0


@pytest.mark.parametrize("index", range(7))
def test_gradients_of_the_largest_rows_match_finite_differences(index):
    """The envelope gradient of each segment's peak equals the checker's peak, differenced."""
    problem = _problems()[index]
    model = PeakModel(problem)
    rng = np.random.default_rng(100 + index)
    n, checked = problem.n_segments, 0
    for times in _random_times(problem, rng, 6):
        point = model.linearise(times)
        for order in problem.limits.active_orders:
            shape = point.block_shape(order)  # (n, J, K)
            rows = point.values[point.block_rows(order)].reshape(shape)
            gradients = point.gradients_of(point.block_rows(order)).reshape(*shape, n)
            for segment in range(n):
                for joint in range(shape[1]):
                    ordered = np.sort(rows[segment, joint])
                    if ordered[-1] - ordered[-2] < 1e-3 * (1.0 + abs(ordered[-1])):
                        continue  # two candidates tie: the peak has a kink there
                    best = int(np.argmax(rows[segment, joint]))
                    numeric = _numeric_gradient(problem, times, order, segment, joint)
                    analytic = gradients[segment, joint, best]
                    scale = np.max(np.abs(numeric)) + 1e-12
                    assert np.max(np.abs(analytic - numeric)) <= 1e-5 * scale
                    checked += 1
    assert checked >= 10


def _numeric_gradient(problem, times, order, segment, joint):
    """Central differences of the checker's peak of (order, segment, joint), step 1e-6 t."""
    gradient = np.zeros(times.size)
    for i in range(times.size):
        step = 1e-6 * times[i] * _unit(times.size, i)
        high = _peak_value(problem, times + step, order, segment, joint)
        low = _peak_value(problem, times - step, order, segment, joint)
        gradient[i] = (high - low) / (2.0 * step[i])
    return gradient


def _unit(n, i):
    unit = np.zeros(n)
    unit[i] = 1.0
    return unit


def test_range_rows_gradient_matches_finite_differences():
    """Near the joint range (the paper task's third joint comes within 5 deg of -40)."""
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    model = PeakModel(problem)
    times = np.array([0.07, 0.05, 0.05, 0.07])
    point = model.linearise(times)
    both = point.block_rows(0)
    lower_rows = both[both.size // 2 :]  # the angle under the lower limit
    best = lower_rows[int(np.argmax(point.values[lower_rows]))]
    assert point.values[best] > RANGE_KEEP  # near the limit: its candidates are exact

    def lowest_angle_excess(t):
        lower, upper = problem.geometry.joint_limits_rad
        return (lower - problem.spline(t).angle_range()[0].min()) / (upper - lower)

    numeric = np.array(
        [
            (
                lowest_angle_excess(times + 1e-7 * _unit(4, i))
                - lowest_angle_excess(times - 1e-7 * _unit(4, i))
            )
            / 2e-7
            for i in range(4)
        ]
    )
    assert point.gradients_of([best])[0] == pytest.approx(numeric, rel=1e-5, abs=1e-9)


def test_qp_hand_derived_case():
    # min x1 + x2 + |x|^2 / 2 s.t. x1 >= 0.5: x = (0.5, -1), multiplier 1 + x1 = 1.5.
    solution = solve_dense_qp(np.eye(2), np.ones(2), np.array([[-1.0, 0.0]]), np.array([-0.5]))
    assert solution.x == pytest.approx([0.5, -1.0], abs=1e-12)
    assert solution.multipliers == pytest.approx([1.5], abs=1e-12)


def test_qp_reports_inconsistent_rows():
    matrix = np.array([[1.0, 0.0], [-1.0, 0.0]])  # x1 <= -1 and x1 >= 1
    assert solve_dense_qp(np.eye(2), np.zeros(2), matrix, np.array([-1.0, -1.0])) is None


def test_qp_random_cases_meet_kkt():
    rng = np.random.default_rng(3)
    for _ in range(200):
        n, m = rng.integers(1, 8), rng.integers(1, 30)
        root = rng.normal(size=(n, n))
        hessian = root @ root.T + 0.1 * np.eye(n)
        gradient = rng.normal(size=n)
        matrix = rng.normal(size=(m, n))
        upper = matrix @ rng.normal(size=n) + rng.uniform(0.0, 1.0, m)  # feasible by design
        solution = solve_dense_qp(hessian, gradient, matrix, upper)
        x, lam = solution.x, solution.multipliers
        slack = upper - matrix @ x
        assert np.all(slack >= -1e-9)
        assert np.all(lam >= 0.0)
        assert np.max(np.abs(lam * slack)) <= 1e-8
        residual = gradient + hessian @ x + matrix.T @ lam
        assert np.max(np.abs(residual)) <= 1e-8 * (1.0 + np.max(np.abs(gradient)))


def _committed_ipopt_totals():
    with open(RESULTS, newline="") as stream:
        rows = [r for r in csv.DictReader(stream) if r["solver"] == "ipopt" and r["seed"] == "0"]
    return {r["case"]: float(r["total_time_s"]) for r in rows}


@pytest.mark.parametrize("solver", ["sqp", "sqp_ipopt"])
@pytest.mark.parametrize("case", sorted(PAPER_CASES))
def test_paper_cases_reach_the_committed_ipopt_optimum(case, solver):
    problem = paper_problem(**PAPER_CASES[case])
    result = solve(problem, solver, seed=0)
    assert result.success, result.message
    assert independent_violation(problem, result.x) <= 1e-9 + 1e-11
    assert result.fun == pytest.approx(_committed_ipopt_totals()[case], rel=1e-9)


def test_seeded_random_tasks_match_ipopt():
    """The random tasks of test_solver_comparison: the SQP's optimum is IPOPT's."""
    rng = np.random.default_rng(2024)
    for _ in range(6):
        problem = random_problem(rng)
        ipopt = solve_ipopt(problem, seed=0)
        sqp = solve(problem, "sqp", seed=0)
        assert ipopt.success and sqp.success, (ipopt.message, sqp.message)
        assert independent_violation(problem, sqp.x) <= 1e-9 + 1e-11
        assert sqp.fun <= ipopt.fun * (1.0 + 1e-7)
        assert sqp.fun == pytest.approx(ipopt.fun, rel=1e-7)


@pytest.mark.parametrize("bounds", [(0.05, 0.1), (0.01, 0.3)])
def test_key_point_on_the_range_end(bounds):
    """The joint range's upper end at the highest key point (the paper's above-place
    point): the range rows at that key point are its fixed angle, gradients of rounding
    noise. Kept in the QP they drove the penalty to 1e14 and the runs stalled 2.1e-4
    (paper box) and 1.7 % (0.01-0.3 s) above the optimum; now 1.1e-6 and 7.3e-7 above
    (IPOPT: 5.2e-6, 2.1e-5). Those gaps are the tolerance's: an interior key point on
    the range's end is feasible only where that joint stops there, a constraint of the
    kind x^2 <= 0, and the reference's point lies up to 1e-9 outside it, which buys
    time at the rate of a square root. Held to each answer's own violation (SQP 8.2e-10
    and 7.1e-10, IPOPT 6.6e-11 and 3.3e-11), the same search finds nothing better by
    1e-7. The reference: IPOPT and a 23-start SQP from the PSO's answer, each checked
    independently."""
    paper = paper_problem(time_bounds_s=bounds)
    low, _ = paper.geometry.joint_limits_rad
    on_end = replace(paper.geometry, joint_limits_rad=(low, float(paper.knots_rad.max())))
    problem = replace(paper, geometry=on_end)
    result = solve(problem, "sqp", seed=0)
    assert result.success, result.message
    assert independent_violation(problem, result.x) <= 1e-9 + 1e-11
    swarm = solve(problem, "improved_pso", seed=0)
    strong = solve(problem, "sqp", seed=1, options={**STRONG_SQP, "starts": (tuple(swarm.x),)})
    ipopt = solve_ipopt(problem, seed=0)
    points = [ipopt.x, strong.x, swarm.x]
    reference = min(
        float(np.sum(x)) for x in points if independent_violation(problem, x) <= 1e-9 + 1e-11
    )
    assert result.fun <= reference * (1.0 + 1e-5)
    for answer in (result, ipopt):
        matched = matched_reference(problem, 1, answer.x, points)
        assert answer.fun <= matched * (1.0 + 1e-7), (answer.solver, answer.fun, matched)


def test_steady_rows_leave_the_qp_only_when_met():
    """A row whose gradient is rounding noise leaves the QP if it is met (to rounding);
    a violated one stays (no step can fix it: the QP is then inconsistent)."""
    gradients = np.array([[1.0, -2.0], [1e-16, -2e-16], [1e-16, 0.0], [3e-11, 1e-10]])
    values = np.array([-0.1, 2.6e-16, 1e-6, 0.0])
    assert _steady_rows(gradients, values).tolist() == [False, True, False, False]
    assert _steady_rows(np.zeros((0, 2)), np.zeros(0)).size == 0


def test_local_run_from_an_infeasible_start_converges():
    problem = paper_problem(max_acceleration_rad_s2=400.0, time_bounds_s=(0.01, 0.1))
    model = PeakModel(problem)
    run = run_local_sqp(model, np.full(4, 0.01), tolerance=1e-9, max_iterations=200)
    assert model.linearise(np.full(4, 0.01)).max_violation > 1.0  # far outside
    assert run.reason == "converged"
    assert independent_violation(problem, run.times_s) <= 1e-9 + 1e-11


def test_same_starts_as_ipopt():
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    assert np.array_equal(
        solve(problem, "sqp", seed=5).history["start_s"],
        solve_ipopt(problem, seed=5).history["start_s"],
    )


@pytest.mark.parametrize("solver", ["sqp", "sqp_ipopt"])
def test_free_family_is_a_clear_solver_error(solver):
    problem = dk.SegmentTimeProblem(
        paper_problem().key_points_mm, dk.KinematicLimits(10.0), degrees=(4, 4, 4, 4)
    )
    result = solve(problem, solver, seed=0)
    assert result.status is dk.SolverStatus.SOLVER_ERROR
    assert "square family" in result.message and "ipopt_free" in result.message


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("max_iterations", 0),
        ("n_random_starts", -1),
        ("include_upper_start", "yes"),
        ("n_fallback_starts", -1),
    ],
)
def test_bad_options_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        solver_spec("sqp").options({field: value})


def test_lockstep_runs_equal_their_runs_alone():
    """Batching the starts shares NumPy calls only: each run gives what it gives alone."""
    problem = paper_problem(max_acceleration_rad_s2=400.0, time_bounds_s=(0.01, 0.1))
    model = PeakModel(problem)
    starts = solve(problem, "sqp", seed=3).history["start_s"]
    together = run_lockstep(model, starts, tolerance=1e-9, max_iterations=200)
    for start, joint in zip(starts, together, strict=True):
        alone = run_local_sqp(model, start, tolerance=1e-9, max_iterations=200)
        assert alone.iterations == joint.iterations
        assert alone.times_s == pytest.approx(joint.times_s, rel=1e-12)


def test_infeasible_box_ends_not_certified_at_its_least_violating_point():
    # 30 ms per segment is far too short for 10 rad/s: every point of the box violates.
    problem = paper_problem(time_bounds_s=(0.01, 0.03))
    result = solve(problem, "sqp", seed=0)
    assert result.status is dk.SolverStatus.NOT_CERTIFIED
    upper = problem.evaluate(problem.upper_bounds_s[None]).check.max_violation[0]
    assert upper > 0.5  # truly infeasible
    # The answer is the least violating point the runs met: no worse than the top corner
    # (the upper-bound start), here better (the shape matters, not only the speed).
    assert result.max_violation <= upper
    assert np.all(result.x <= 0.03 + 1e-15)


def test_no_fallback_starts_when_asked_for_none():
    infeasible = paper_problem(time_bounds_s=(0.01, 0.03))  # nothing certifies
    result = solve(infeasible, "sqp", seed=3, options={"n_fallback_starts": 0})
    assert result.status is dk.SolverStatus.NOT_CERTIFIED
    assert result.info["fallback_starts"] == 0
    default = solve(infeasible, "sqp", seed=3).history["start_s"]
    np.testing.assert_array_equal(result.history["start_s"], default[: result.info["n_starts"]])


def test_the_fallback_starts_run_only_when_nothing_certifies():
    from delta_ocp.solvers.starts import FALLBACK_RANDOM_STARTS

    certified = solve(paper_problem(time_bounds_s=(0.01, 0.1)), "sqp", seed=3)
    assert certified.success and certified.info["fallback_starts"] == 0
    assert "random starts added" not in certified.message
    infeasible = paper_problem(time_bounds_s=(0.01, 0.03))  # every point violates (above)
    result = solve(infeasible, "sqp", seed=3)
    assert result.status is dk.SolverStatus.NOT_CERTIFIED
    assert result.info["fallback_starts"] == FALLBACK_RANDOM_STARTS
    starts = result.history["start_s"]
    assert starts.shape == (result.info["n_starts"], 4) == (len(result.info["iterations"]), 4)
    fallback = starts[-FALLBACK_RANDOM_STARTS:]
    # Drawn in the box, from their own seed stream: not the default random starts again.
    assert np.all((fallback >= 0.01) & (fallback <= 0.03))
    default = starts[:-FALLBACK_RANDOM_STARTS]
    assert not any(np.allclose(row, other) for row in fallback for other in default)
    again = solve(infeasible, "sqp", seed=3).history["start_s"]
    assert np.array_equal(again, starts)
    other_seed = solve(infeasible, "sqp", seed=4).history["start_s"][-FALLBACK_RANDOM_STARTS:]
    assert not np.allclose(other_seed, fallback)


@pytest.mark.parametrize("index", range(7))
def test_kept_rows_are_the_rows_above_their_threshold_each_candidate_once(index):
    # Brute force over pairs: a row above its keep threshold is kept unless an earlier
    # row of its polynomial (same group) at the same candidate (|s - s'| <= 1e-12) is,
    # and no two kept rows of a polynomial share a candidate; batches of several
    # vectors keep what each vector alone keeps.
    problem = _problems()[index]
    model = PeakModel(problem)
    layout = model.layout
    rng = np.random.default_rng(100 + index)
    times = _random_times(problem, rng, 6)
    batch = model.linearise_batch(times)
    for vector in range(len(times)):
        alone = model.linearise(times[vector])
        kept = batch.kept[vector]
        assert np.array_equal(kept, alone.kept)
        assert np.all(np.diff(kept) > 0)
        above = np.flatnonzero(batch.values[vector] > layout.keep)
        points = batch.points[vector]
        expected = []
        for row in above:
            twins = [
                other
                for other in expected
                if layout.group[other] == layout.group[row]
                and abs(points[other] - points[row]) <= 1e-12
            ]
            if not twins:
                expected.append(row)
        # The same set, up to which copy of a twin pair is kept (equal rows either way).
        assert len(kept) == len(expected)
        for row in kept:
            assert batch.values[vector, row] > layout.keep[row]
        for a in range(len(kept)):
            for b in range(a + 1, len(kept)):
                same = layout.group[kept[a]] == layout.group[kept[b]]
                assert not (same and abs(points[kept[a]] - points[kept[b]]) <= 1e-12)


@pytest.mark.parametrize("index", range(7))
def test_a_batchs_kept_gradients_are_each_vectors_own(index):
    # The batch computes every vector's kept rows' gradients in one call; each must be
    # what that vector's own linearisation gives row by row.
    problem = _problems()[index]
    model = PeakModel(problem)
    times = _random_times(problem, np.random.default_rng(200 + index), 5)
    batch = model.linearise_batch(times)
    for vector in range(len(times)):
        alone = model.linearise_batch(times[vector][None])
        rows = alone.kept[0]
        one_by_one = np.array([alone.gradients_of(0, rows[[i]])[0] for i in range(rows.size)])
        np.testing.assert_allclose(
            batch.point(vector).kept_gradients, one_by_one.reshape(rows.size, problem.n_segments),
            rtol=1e-12, atol=1e-12 * np.max(np.abs(one_by_one), initial=1.0),
        )  # fmt: skip


def test_restoration_brings_a_point_inside_by_the_least_change():
    """A point just outside, a time on its upper bound: the least-norm steps of
    ``restore`` bring it inside the independent checker's limits, no farther from it (to
    first order) than the certified point the perturbation left or the exact scaling."""
    from delta_ocp.check.scaling import certify_by_scaling
    from delta_ocp.solvers.peak_sqp.restoration import restore

    loose = paper_problem(max_acceleration_rad_s2=400.0, time_bounds_s=(0.01, 0.1))
    optimum = solve(loose, "sqp", seed=0).x
    assert independent_violation(loose, optimum) <= 1e-9
    # The same task with the upper bound on the longest segment's optimal time.
    problem = replace_bounds(loose, (0.01, float(optimum.max())))
    outside = optimum.copy()
    outside[int(np.argmin(optimum))] *= 1.0 - 1e-4  # the shortest segment a bit faster
    assert independent_violation(problem, outside) > 1e-6
    restored = restore(PeakModel(problem), outside)
    assert restored is not None
    lower, upper = problem.time_bounds_s
    assert np.all((restored >= lower) & (restored <= upper))
    assert independent_violation(problem, restored) <= 1e-9
    scaled, _, certified = certify_by_scaling(problem, outside, tolerance=1e-9)
    assert certified
    nearest_known = min(np.linalg.norm(optimum - outside), np.linalg.norm(scaled - outside))
    assert np.linalg.norm(restored - outside) <= 1.01 * nearest_known


def test_restoration_gives_up_on_an_infeasible_box():
    from delta_ocp.solvers.peak_sqp.restoration import restore

    problem = paper_problem(time_bounds_s=(0.01, 0.03))  # every point violates (see above)
    assert restore(PeakModel(problem), problem.upper_bounds_s) is None


def replace_bounds(problem, bounds):
    """``problem`` with other segment-time bounds."""
    return dk.SegmentTimeProblem(
        problem.key_points_mm, problem.limits, time_bounds_s=bounds, degrees=problem.degrees
    )


def test_restored_points_pass_the_independent_check():
    """Optima of the paper's a400 case, random tasks and a jerk-limited one moved by up to
    1e-3 of each time, mostly outside the limits: ``restore`` returns a point in the box
    that the independent checker passes, never far (its steps are the least changes, so
    about the perturbation away at most)."""
    from delta_ocp.solvers.peak_sqp.restoration import restore

    rng = np.random.default_rng(11)
    restored = 0
    for index, problem in enumerate(_problems()[:6]):  # the 3-5-3 task has no feasible point
        result = solve(problem, "sqp", seed=index)
        assert result.success
        optimum = result.x
        model = PeakModel(problem)
        lower, upper = problem.time_bounds_s
        for _ in range(6):
            moved = np.clip(optimum * (1.0 + rng.uniform(-1e-3, 1e-3, optimum.size)), lower, upper)
            point = restore(model, moved)
            assert point is not None  # next to a feasible point, the steps always arrive
            restored += independent_violation(problem, moved) > 1e-9
            assert np.all((point >= lower) & (point <= upper))
            assert independent_violation(problem, point) <= 1e-9 + 1e-11
            assert np.abs(point - moved).max() <= 4e-3 * optimum.max()
    assert restored >= 10  # most moves went outside, and came back
