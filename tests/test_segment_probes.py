"""Segment probes (``segment_probes = true``): the probe starts, and never a worse answer.

The probes only add candidates, so the answer is the default's unless a probe certifies
lower by more than ``PROBE_GAIN``; on the paper's four cases every start reaches one
optimum, so the answer must be the default's to the bit. That they fix the varied
run's known misses is judged against that run's reference in
``tests/test_never_miss_varied.py`` (``test_segment_probes_fix_the_known_misses``).
"""

from __future__ import annotations

import numpy as np
import pytest

from delta_ocp.errors import DeltaOCPError
from delta_ocp.problem import paper_problem
from delta_ocp.solvers.registry import solve
from delta_ocp.solvers.segment_probes import probe_starts

PAPER_CASES = [
    {},
    {"time_bounds_s": (0.01, 0.1)},
    {"max_acceleration_rad_s2": 400.0},
    {"max_acceleration_rad_s2": 400.0, "time_bounds_s": (0.01, 0.1)},
]


def test_probe_starts_put_one_segment_on_its_lower_bound():
    problem = paper_problem(time_bounds_s=(0.01, 0.1))
    rows = probe_starts(problem, [0.05, 0.02, 0.01, 0.01 * (1 + 1e-8)])
    # t3 is on the bound and t4 within AT_BOUND of it: no probe for either.
    np.testing.assert_array_equal(
        rows, [[0.01, 0.02, 0.01, 0.01 * (1 + 1e-8)], [0.05, 0.01, 0.01, 0.01 * (1 + 1e-8)]]
    )
    assert probe_starts(problem, [0.01] * 4).shape == (0, 4)


@pytest.mark.parametrize("solver", ["sqp", "ipopt"])
@pytest.mark.parametrize("case", range(len(PAPER_CASES)))
def test_probes_keep_the_default_answer_where_none_is_lower(solver, case):
    problem = paper_problem(**PAPER_CASES[case])
    default = solve(problem, solver, seed=3)
    probed = solve(problem, solver, seed=3, options={"segment_probes": True})
    assert default.success and probed.success
    np.testing.assert_array_equal(probed.x, default.x)
    probes = probed.info["segment_probes"]
    assert probes["kept"] == "first" and probes["first_total_s"] == default.fun
    # each probe's run ends on the same optimum (within the certificate's slack)
    assert probes["probe_total_s"] == pytest.approx(default.fun, rel=1e-8)
    assert probes["n_probes"] == int(np.sum(default.x > problem.time_bounds_s[0] * (1 + 1e-6)))


@pytest.mark.parametrize(
    ("options", "probed"),
    [
        ({}, {"sqp"}),  # the default: the SQP's probes
        ({"segment_probes": True}, {"sqp", "ipopt"}),
        ({"segment_probes": True, "sqp_probes": False}, {"sqp", "ipopt"}),
        ({"sqp_probes": False}, set()),
    ],
)
def test_sqp_ipopt_probes_the_sqp_by_default(options, probed):
    problem = paper_problem()
    result = solve(problem, "sqp_ipopt", seed=0, options=options)
    assert result.success
    assert result.info["chosen"] in {"sqp", "ipopt"}
    assert {key for key in ("sqp", "ipopt") if f"{key}_probes_kept" in result.info} == probed
    assert all(result.info[f"{key}_probes_kept"] == "first" for key in probed)
    without = solve(problem, "sqp_ipopt", seed=0, options={"sqp_probes": False})
    np.testing.assert_array_equal(result.x, without.x)  # one optimum: no probe is lower


@pytest.mark.parametrize("solver", ["sqp", "ipopt"])
def test_no_probe_where_every_segment_is_on_its_lower_bound(solver):
    # 10 rad/s binds with two segments above 0.05 s; ten times the limit leaves the box's
    # lower corner feasible, so it is the optimum and there is no segment to probe.
    problem = paper_problem(max_velocity_rad_s=100.0)
    default = solve(problem, solver, seed=1)
    probed = solve(problem, solver, seed=1, options={"segment_probes": True})
    np.testing.assert_array_equal(default.x, [0.05] * 4)
    np.testing.assert_array_equal(probed.x, default.x)
    assert probed.info["segment_probes"]["n_probes"] == 0
    assert probed.info["segment_probes"]["kept"] == "first"
    assert "no probes (every t_k on its lower bound)" in probed.message


@pytest.mark.parametrize("solver", ["sqp", "ipopt", "sqp_ipopt"])
def test_segment_probes_must_be_a_bool(solver):
    with pytest.raises(DeltaOCPError, match="segment_probes must be true or false, got 'yes'"):
        solve(paper_problem(), solver, seed=0, options={"segment_probes": "yes"})
