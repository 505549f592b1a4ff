"""Seeds in one swarm: the joint run of the PSO solvers against their one-by-one runs.

The reference is the sequential ``pso.minimize`` / ``delta_ocp.solve`` path (itself
tested against an independent reference loop in test_pso.py); every comparison is
bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import delta_ocp as dk
import pso
from delta_ocp.solvers import swarm
from delta_ocp.solvers.registry import solve, solve_seeds
from experiments.cli import default_config_text
from experiments.config import parse_config
from experiments.runner import RunSpec, execute_batch, execute_run, plan_batches, plan_runs

SEEDS = [0, 5, 17]
STATE_FIELDS = [f.name for f in dataclasses.fields(pso.SwarmState)]


@pytest.fixture(scope="module")
def paper_config():
    return parse_config(default_config_text("paper"))


@pytest.mark.parametrize("variant", ["improved", "standard"])
@pytest.mark.parametrize("handling", ["death_penalty", "graded"])
@pytest.mark.parametrize("lower_bound_s", [0.05, 0.01])
def test_every_iterate_of_every_seed_equals_its_sequential_run(variant, handling, lower_bound_s):
    problem = dk.paper_problem(time_bounds_s=(lower_bound_s, 0.1))
    objective = swarm.swarm_objective(problem)
    options = pso.PSOOptions(n_iterations=30, constraint_handling=handling)
    box = (problem.lower_bounds_s, problem.upper_bounds_s)
    joint = []
    pso.minimize_seeds(
        objective, *box, seeds=SEEDS, variant=variant, options=options,
        callback=lambda n, states: joint.append(states),
    )  # fmt: skip
    for i, seed in enumerate(SEEDS):
        alone = []
        pso.minimize(
            objective, *box, variant=variant, options=options, seed=seed,
            callback=lambda n, state, kept=alone: kept.append(state),
        )  # fmt: skip
        assert len(alone) == len(joint) == options.n_iterations
        for n, state in enumerate(alone):
            for name in STATE_FIELDS:  # positions, velocities, personal and global bests
                np.testing.assert_array_equal(
                    getattr(joint[n][i], name),
                    getattr(state, name),
                    err_msg=f"seed {seed}, iteration {n + 1}, {name}",
                )


def _same_result(joint, alone) -> None:
    for field in dataclasses.fields(alone):
        if field.name in {"wall_time_s", "certificate", "trajectory"}:
            continue
        a, b = getattr(joint, field.name), getattr(alone, field.name)
        if field.name == "history":
            assert a.keys() == b.keys()
            for key in b:
                np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        else:  # arrays and scalars alike, NaN equal to NaN
            np.testing.assert_equal(a, b, err_msg=field.name)
    np.testing.assert_equal(
        dataclasses.asdict(joint.certificate), dataclasses.asdict(alone.certificate)
    )


@pytest.mark.parametrize("label", ["improved_pso_graded", "standard_pso"])
def test_registry_joint_results_equal_one_by_one_results(paper_config, label):
    """The paper config's own settings (graded handling included), full 20 x 200 runs."""
    solver = paper_config.solver(label)
    problem = paper_config.problem("paper-v10_t0.01")
    joint = solve_seeds(problem, solver.solver, SEEDS, options=solver.options)
    for result, seed in zip(joint, SEEDS, strict=True):
        _same_result(result, solve(problem, solver.solver, seed=seed, options=solver.options))
    # The wall time of each row is its share of the joint run.
    assert len({r.wall_time_s for r in joint}) == 1 and joint[0].wall_time_s > 0.0


def test_seed_groups_beyond_the_joint_row_cap_give_the_same_results(monkeypatch):
    problem = dk.paper_problem(time_bounds_s=(0.01, 0.1))
    options = pso.PSOOptions(n_particles=10, n_iterations=20)
    seeds = [3, 1, 4, 1, 5]
    whole = swarm.solve_swarm_seeds(problem, options, seeds, variant="improved")
    monkeypatch.setattr(swarm, "MAX_JOINT_ROWS", 25)  # groups of 2 seeds
    grouped = swarm.solve_swarm_seeds(problem, options, seeds, variant="improved")
    for a, b in zip(whole, grouped, strict=True):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.history["best_fitness"], b.history["best_fitness"])


def test_non_swarm_solvers_run_seed_by_seed_through_solve_seeds():
    problem = dk.paper_problem()
    results = solve_seeds(problem, "ipopt", [0], options={"n_random_starts": 0})
    assert [r.seed for r in results] == [0] and results[0].success


def test_runner_batches_the_swarm_seeds_of_each_case_and_keeps_ipopt_runs_apart(paper_config):
    specs = plan_runs(paper_config)
    batches = plan_batches(specs)
    assert [spec for batch in batches for spec in batch.specs] != []
    assert sorted(s.key for b in batches for s in b.specs) == sorted(s.key for s in specs)
    single = {"ipopt", "sqp"}  # no joint path for several seeds: one run per batch
    swarms = {s.name for s in paper_config.solvers if s.solver not in single}
    for batch in batches:
        keys = {(spec.case, spec.solver.name) for spec in batch.specs}
        assert len(keys) == 1
        ((_, label),) = keys
        assert len(batch.specs) == (len(paper_config.solver(label).seeds) if label in swarms else 1)
    assert len(batches) == len(paper_config.cases) * (len(swarms) + 30 * len(single))


def test_runner_rows_of_a_batch_equal_the_rows_of_single_runs(paper_config):
    case = paper_config.case("paper-v10_a400_t0.01")
    problem = paper_config.problem(case)
    solver = paper_config.solver("standard_pso_graded")
    specs = tuple(RunSpec(case.id, solver, seed, problem) for seed in (2, 9))
    (batch,) = plan_batches(list(specs))
    joint = execute_batch(batch)
    for finished, spec in zip(joint, specs, strict=True):
        alone = execute_run(spec)
        row, reference = finished.record.row(), alone.record.row()
        assert row.pop("wall_time_s") > 0.0 and reference.pop("wall_time_s") > 0.0
        np.testing.assert_equal(row, reference)  # NaN (unlimited jerk) equal to NaN
        assert finished.history.keys() == alone.history.keys()
        for key in alone.history:
            np.testing.assert_array_equal(finished.history[key], alone.history[key])
