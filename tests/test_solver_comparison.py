"""PSO against IPOPT on the same problems, in the spirit of Ruckig's check_comparison.

IPOPT's certified optimum must never be longer than the best PSO result (beyond
1e-6 s), and every result a solver reports as feasible must pass the exact
checker independently of the solver's own bookkeeping.
"""

from __future__ import annotations

import numpy as np
import pytest

import delta_ocp as dk
from delta_ocp.solvers.segment_nlp.solve import solve_ipopt
from delta_ocp.solvers.swarm import solve_pso

CERTIFICATE_TOLERANCE = 1e-9
SMALL_SWARM = {"n_particles": 20, "n_iterations": 120}


def random_problem(rng: np.random.Generator) -> dk.SegmentTimeProblem:
    """Return a random reachable gate task with random limits and bounds, feasible at the top."""
    while True:
        pick = np.array([*rng.uniform(-350, 350, 2), rng.uniform(700, 850)])
        place = np.array([*rng.uniform(-350, 350, 2), rng.uniform(700, 850)])
        lift = rng.uniform(20, 80)
        path = dk.gate_path(pick, place, lift, mid_lift_mm=rng.uniform(0, 60))
        limits = dk.KinematicLimits(
            max_velocity_rad_s=rng.uniform(4, 15),
            max_acceleration_rad_s2=rng.uniform(150, 800) if rng.random() < 0.5 else None,
        )
        bounds = (rng.uniform(0.01, 0.06), rng.uniform(0.1, 0.3))
        try:
            problem = dk.SegmentTimeProblem(path.points_mm, limits, time_bounds_s=bounds)
        except dk.DeltaOCPError:
            continue  # unreachable or outside the joint range: draw again
        if problem.evaluate(problem.upper_bounds_s[None]).check.feasible[0]:
            return problem


def assert_certified(problem: dk.SegmentTimeProblem, result: dk.OptimizationResult) -> None:
    check = problem.evaluate(result.x[None]).check
    assert check.max_violation[0] <= CERTIFICATE_TOLERANCE
    assert np.all(result.x >= problem.lower_bounds_s - 1e-12)
    assert np.all(result.x <= problem.upper_bounds_s + 1e-12)
    assert result.fun == pytest.approx(float(np.sum(result.x)), abs=1e-12)


def compare_on(problem: dk.SegmentTimeProblem, seeds) -> tuple[float, float]:
    pso_results = [
        solve_pso(problem, variant=variant, seed=seed, options=SMALL_SWARM)
        for variant in ("improved", "standard")
        for seed in seeds
    ]
    starts = [r.x for r in pso_results if r.success]
    ipopt = solve_ipopt(problem, seed=0)  # no PSO start: IPOPT on its own
    assert ipopt.success, ipopt.message
    assert_certified(problem, ipopt)
    for r in pso_results:
        if r.success:
            assert_certified(problem, r)
    best_pso = min((r.fun for r in pso_results if r.success), default=np.inf)
    assert starts, "no PSO run found a feasible point on a problem feasible at the top bound"
    # Started from the PSO results as well, IPOPT can only improve on them.
    polished = solve_ipopt(problem, seed=0, starts=starts)
    assert polished.success, polished.message
    assert_certified(problem, polished)
    assert polished.fun <= best_pso + 1e-12
    return ipopt.fun, best_pso


@pytest.mark.parametrize("problem_seed", range(50))
def test_ipopt_never_longer_than_best_pso(problem_seed):
    problem = random_problem(np.random.default_rng(1000 + problem_seed))
    ipopt_total, best_pso_total = compare_on(problem, seeds=(0,))
    assert ipopt_total <= best_pso_total + 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("problem_seed", range(50, 300))
def test_ipopt_never_longer_than_best_pso_many(problem_seed):
    problem = random_problem(np.random.default_rng(1000 + problem_seed))
    ipopt_total, best_pso_total = compare_on(problem, seeds=(0, 1, 2))
    assert ipopt_total <= best_pso_total + 1e-6


def test_paper_setting_improved_pso_30_seeds_within_half_percent_of_ipopt():
    problem = dk.paper_problem()
    ipopt = solve_ipopt(problem, seed=0)
    assert ipopt.success
    assert_certified(problem, ipopt)
    results = [solve_pso(problem, variant="improved", seed=seed) for seed in range(30)]
    for r in results:
        assert r.success
        assert_certified(problem, r)
    median = float(np.median([r.fun for r in results]))
    assert median <= ipopt.fun * 1.005
    assert min(r.fun for r in results) >= ipopt.fun - 1e-6
