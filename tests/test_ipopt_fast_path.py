"""The fast certified IPOPT path (scaled start, corrected slots) against the old one.

References: the committed paper results (``results/paper/runs.csv``, made by the old
path), the old path itself on seeded random tasks (``LEGACY_STARTS`` with the
first-order exchange), and, for the parts, the independent checker of ``conftest``
(numpy.polynomial roots in local time) and hand-derived values.
"""

from __future__ import annotations

import csv
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from conftest import independent_violation
from test_solver_comparison import random_problem

from delta_ocp.problem import paper_problem
from delta_ocp.result import SolverStatus
from delta_ocp.solvers.segment_nlp.build import SLOT_WINDOW, _corrected_point
from delta_ocp.solvers.segment_nlp.solve import LEGACY_STARTS, solve_ipopt
from delta_ocp.solvers.starts import (
    rate_shape_starts,
    rate_shapes,
    scaled_sample_starts,
)

RUNS_CSV = Path(__file__).resolve().parents[1] / "results" / "paper" / "runs.csv"
OLD_PATH = {**LEGACY_STARTS, "slot_correction": False}
SAME = 1e-9  # relative: the certificate accepts a 1e-9 excess, so optima agree to about that

#: The paper config's cases (experiments/configs/paper.toml) as paper_problem arguments.
PAPER_CASES = {
    "paper-v10_t0.05": {},
    "paper-v10_t0.01": {"time_bounds_s": (0.01, 0.1)},
    "paper-v10_a400_t0.05": {"max_acceleration_rad_s2": 400.0},
    "paper-v10_a400_t0.01": {"max_acceleration_rad_s2": 400.0, "time_bounds_s": (0.01, 0.1)},
}


def _committed_ipopt_totals() -> dict[str, list[float]]:
    totals: dict[str, list[float]] = {}
    with RUNS_CSV.open(newline="") as stream:
        for row in csv.DictReader(stream):
            if row["solver"] == "ipopt":
                totals.setdefault(row["case"], []).append(float(row["total_time_s"]))
    return totals


@pytest.mark.parametrize("case", sorted(PAPER_CASES))
def test_default_reaches_the_committed_paper_optimum(case):
    committed = _committed_ipopt_totals()[case]
    assert len(committed) == 30
    result = solve_ipopt(paper_problem(**PAPER_CASES[case]), seed=0)
    assert result.success, result.message
    for total in committed:
        assert result.fun == pytest.approx(total, rel=SAME)


@pytest.mark.parametrize("problem_seed", range(6))
def test_default_reaches_the_old_paths_optimum_on_random_tasks(problem_seed):
    problem = random_problem(np.random.default_rng(1000 + problem_seed))
    new = solve_ipopt(problem, seed=0)
    old = solve_ipopt(problem, seed=0, **OLD_PATH)
    assert new.success and old.success, (new.message, old.message)
    assert independent_violation(problem, new.x) <= 1e-9 + 1e-11
    assert new.fun == pytest.approx(old.fun, rel=SAME)


def test_scaled_start_is_certified_and_on_the_rate_limit():
    # Velocity only, no time bound active at the scaled uniform vector: lambda puts the
    # largest velocity peak exactly on the limit, so the independent check is ~0, not < 0.
    problem = paper_problem(time_bounds_s=(0.001, 10.0))
    start = scaled_sample_starts(problem, np.random.default_rng(0), 1, 1e-9)
    assert start.shape == (1, 4)
    assert np.allclose(start[0], start[0, 0])  # one sample: the uniform shape
    assert -1e-9 <= independent_violation(problem, start[0]) <= 1e-9


def test_scaled_start_is_the_cheapest_certified_sample():
    problem = paper_problem(max_acceleration_rad_s2=400.0, time_bounds_s=(0.01, 0.1))
    many = scaled_sample_starts(problem, np.random.default_rng(5), 256, 1e-9)
    uniform = scaled_sample_starts(problem, np.random.default_rng(5), 1, 1e-9)
    assert independent_violation(problem, many[0]) <= 1e-9 + 1e-11
    assert np.all((many >= 0.01) & (many <= 0.1))
    assert many.sum() <= uniform.sum()  # the uniform shape is one of the 256


def test_rate_shape_is_the_slowest_joints_time_at_the_rate_limit():
    # Hand-derived: segment k needs max_j |q_{k+1,j} - q_kj| / v_j at the velocity limit
    # and sqrt(|dq| / a_j) at the acceleration limit; the end segments 1.5 times that.
    problem = paper_problem(max_acceleration_rad_s2=400.0)
    rise = np.abs(np.diff(problem.knots_rad, axis=0))
    by_hand = np.array(
        [max(max(d / 10.0, np.sqrt(d / 400.0)) for d in row) for row in rise]
    ) * np.array([1.5, 1.0, 1.0, 1.5])
    shapes = rate_shapes(problem, np.random.default_rng(0), 8)
    assert shapes.shape == (8, 4)
    np.testing.assert_allclose(shapes[0], by_hand, rtol=1e-14)
    np.testing.assert_allclose(shapes[1], np.sqrt(by_hand / by_hand.max()), rtol=1e-14)
    ratios = shapes[2:] / by_hand
    assert np.all((ratios >= 0.7) & (ratios <= 1.3)) and np.ptp(ratios) > 0.1


@pytest.mark.parametrize("bounds", [(0.01, 0.1), (0.05, 0.1), (0.055, 0.09)])
def test_rate_shape_start_is_certified_inside_the_bounds(bounds):
    # (0.055, 0.09): 98 % of the scaled shapes leave the box, are clipped and scaled again.
    problem = paper_problem(max_acceleration_rad_s2=400.0, time_bounds_s=bounds)
    start = rate_shape_starts(problem, np.random.default_rng(3), 256, 1e-9)
    assert start.shape == (1, 4)
    assert np.all((start >= bounds[0]) & (start <= bounds[1]))
    assert independent_violation(problem, start[0]) <= 1e-9 + 1e-11


def test_cheap_policy_runs_the_random_and_the_rate_shape_start():
    problem = paper_problem(max_acceleration_rad_s2=400.0, time_bounds_s=(0.01, 0.1))
    result = solve_ipopt(
        problem, seed=4, n_rate_shapes=256, n_random_starts=0, include_upper_start=False
    )
    rng = np.random.default_rng
    expected = np.vstack(
        [
            scaled_sample_starts(problem, rng([4, 1]), 256, 1e-9),
            rate_shape_starts(problem, rng([4, 2]), 256, 1e-9),
        ]
    )
    np.testing.assert_array_equal(result.history["start_s"], expected)
    assert result.success and result.info["n_starts"] == 2


def test_no_certified_sample_gives_no_start():
    problem = paper_problem(time_bounds_s=(0.005, 0.01))  # infeasible (see test_nlp)
    start = scaled_sample_starts(problem, np.random.default_rng(0), 64, 1e-9)
    assert start.shape == (0, 4)


def test_infeasible_verdict_still_needs_the_legacy_starts():
    problem = paper_problem(time_bounds_s=(0.005, 0.01))
    result = solve_ipopt(problem, seed=0)
    assert result.status is SolverStatus.INFEASIBLE
    # Nothing certified, so the old path ran too: its upper bound + 3 random starts
    # (the last four outcomes) all found the first-order relaxation infeasible.
    assert result.info["n_starts"] == 8  # upper + 3 random (corrected), then the old 4
    assert all(result.info["relaxation_infeasible"][-4:])


def _corrected_function(degree: int, order: int) -> ca.Function:
    coeffs = ca.SX.sym("c", degree + 1)
    slot = ca.SX.sym("slot")
    return ca.Function("corrected", [coeffs, slot], [_corrected_point(coeffs, order, slot)])


@pytest.mark.parametrize("degree, order", [(3, 0), (4, 0), (4, 1), (4, 2), (5, 1)])
def test_corrected_point_stays_in_the_segment(degree, order):
    # Whatever the variables, the row is evaluated inside [0, 1]: still a relaxation.
    corrected = _corrected_function(degree, order)
    rng = np.random.default_rng(degree * 10 + order)
    for _ in range(500):
        coeffs = rng.normal(size=degree + 1) * 10.0 ** rng.uniform(-6, 6)
        slot = rng.uniform(1e-9, 1.0 - 1e-9)
        point = float(corrected(coeffs, slot))
        assert 0.0 <= point <= 1.0
        window = min(slot, 1.0 - slot, SLOT_WINDOW)
        assert abs(point - slot) <= window * (1.0 + 1e-12)  # tanh saturates at 1


def test_corrected_point_follows_a_quadratic_peak_to_third_order():
    # p(s) = -(s - 0.4)^2: the Newton step from slot sigma is exactly 0.4 - sigma, and
    # the tanh safeguard shortens it to w tanh((0.4 - sigma) / w), w = min(sigma,
    # 1 - sigma, SLOT_WINDOW) (hand-derived), so the point misses the peak by
    # |h|^3 / (3 w^2) + O(h^5) for sigma = 0.4 + h: p there is off by O(h^6).
    corrected = _corrected_function(2, 0)
    coeffs = [-0.16, 0.8, -1.0]  # -(s - 0.4)^2, lowest power first
    for h in (0.1, -0.1, 0.01, -0.01, 0.001):
        slot = 0.4 + h
        window = min(slot, 1.0 - slot, SLOT_WINDOW)
        point = float(corrected(coeffs, slot))
        assert point == pytest.approx(slot + window * np.tanh(-h / window), abs=1e-14)
        assert abs(point - 0.4) <= abs(h) ** 3 / (3.0 * window**2) + 1e-15
