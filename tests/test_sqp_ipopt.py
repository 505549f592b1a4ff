"""``sqp_ipopt``: both certified solvers from the same starts, the lower answer kept.

Its reach on the tasks where one solver alone misses is tested against the varied
run's independent reference (``test_never_miss_varied``), its paper optima beside the
SQP's (``test_sqp``, with the error on a family neither can solve); here: never worse than
either solver alone (the SQP's segment probes on by default), the verdict of an
infeasible box, and its options.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import independent_violation
from test_solver_comparison import random_problem

import delta_ocp as dk
from delta_ocp.problem import paper_problem
from delta_ocp.solvers.registry import solve, solver_spec


def test_never_worse_than_either_solver_alone():
    """Seeded random tasks: the answer is the lower of the SQP's with its segment probes
    and IPOPT's, bit for bit, so never above either solver's default answer."""
    rng = np.random.default_rng(2025)
    for seed in range(4):
        problem = random_problem(rng)
        both = solve(problem, "sqp_ipopt", seed=seed)
        sqp = solve(problem, "sqp", seed=seed, options={"segment_probes": True})
        defaults = [solve(problem, name, seed=seed) for name in ("sqp", "ipopt")]
        assert both.success, both.message
        assert independent_violation(problem, both.x) <= 1e-9 + 1e-11
        assert both.fun == min(r.fun for r in (sqp, defaults[1]) if r.success)
        assert both.fun <= min(r.fun for r in defaults if r.success)
        assert both.info["chosen"] in {"sqp", "ipopt"}
        assert both.info["sqp_total_s"] == sqp.fun
        assert both.info["ipopt_total_s"] == defaults[1].fun
        assert both.info["sqp_probes_kept"] in {"first", "probe"}


def test_infeasible_box_is_ipopts_verdict():
    # 30 ms per segment is far too short for 10 rad/s: every point of the box violates,
    # the SQP ends not certified and IPOPT reports every start's relaxation infeasible.
    problem = paper_problem(time_bounds_s=(0.01, 0.03))
    result = solve(problem, "sqp_ipopt", seed=0)
    assert solve(problem, "ipopt", seed=0).status is dk.SolverStatus.INFEASIBLE
    assert result.status is dk.SolverStatus.INFEASIBLE
    assert not result.success


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("n_random_starts", -1),
        ("include_upper_start", "yes"),
        ("max_iterations", 5),
        ("sqp_probes", 1),
    ],
)
def test_bad_options_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        solver_spec("sqp_ipopt").options({field: value})
