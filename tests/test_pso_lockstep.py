"""``pso.minimize_seeds`` against the sequential ``pso.minimize``, iteration by iteration."""

import dataclasses

import numpy as np
import pytest

import pso
from pso import PSOOptions, minimize, minimize_seeds

SEEDS = [0, 3, 7, 11]
STATE_FIELDS = [f.name for f in dataclasses.fields(pso.SwarmState)]


def sometimes_failing_hyperbola(x):
    """min x0 + x1 s.t. x0 x1 >= 1, with NaN values (failed evaluations) where x0 > 2.5."""
    f = x.sum(axis=1)
    return np.where(x[:, 0] > 2.5, np.nan, f), np.maximum(0.0, 1.0 - x[:, 0] * x[:, 1])


def _sequential_states(objective, lower, upper, variant, options, seed):
    states = []
    result = minimize(
        objective,
        lower,
        upper,
        variant=variant,
        options=options,
        seed=seed,
        callback=lambda n, state: states.append(state),
    )
    return result, states


def _assert_same_result(batched, sequential):
    for field in dataclasses.fields(pso.PSOResult):
        a, b = getattr(batched, field.name), getattr(sequential, field.name)
        if field.name == "wall_time_s":
            continue
        if isinstance(b, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=field.name)
            assert a.dtype == b.dtype, field.name
        else:
            assert a == b, field.name


@pytest.mark.parametrize("variant", ["improved", "standard"])
@pytest.mark.parametrize("handling", ["death_penalty", "graded"])
@pytest.mark.parametrize("bound_handling", ["absorb", "reflect"])
def test_every_iterate_equals_the_sequential_run(variant, handling, bound_handling):
    options = PSOOptions(
        n_particles=9,
        n_iterations=40,
        constraint_handling=handling,
        bound_handling=bound_handling,
    )
    lower, upper = [0.1, 0.1], [3.0, 3.0]
    batched_states = []
    results = minimize_seeds(
        sometimes_failing_hyperbola,
        lower,
        upper,
        seeds=SEEDS,
        variant=variant,
        options=options,
        callback=lambda n, states: batched_states.append(states),
    )
    assert len(results) == len(SEEDS) and len(batched_states) == options.n_iterations
    for i, seed in enumerate(SEEDS):
        sequential, states = _sequential_states(
            sometimes_failing_hyperbola, lower, upper, variant, options, seed
        )
        _assert_same_result(results[i], sequential)
        for n, state in enumerate(states):
            for name in STATE_FIELDS:  # positions, velocities, personal and global bests
                np.testing.assert_array_equal(
                    getattr(batched_states[n][i], name),
                    getattr(state, name),
                    err_msg=f"seed {seed}, iteration {n + 1}, {name}",
                )


def test_one_objective_call_per_iteration_on_all_seeds():
    shapes = []

    def sphere(x):
        shapes.append(x.shape)
        return np.sum((x - 0.3) ** 2, axis=1)

    options = PSOOptions(n_particles=5, n_iterations=7)
    minimize_seeds(sphere, [0, 0, 0], [1, 1, 1], seeds=[4, 2], options=options)
    assert shapes == [(10, 3)] * 8


def test_seed_order_and_repeats_do_not_couple_the_runs():
    def sphere(x):
        return np.sum((x - 0.3) ** 2, axis=1)

    options = PSOOptions(n_iterations=30)
    forward = minimize_seeds(sphere, [0, 0], [1, 1], seeds=[1, 2, 1], options=options)
    backward = minimize_seeds(sphere, [0, 0], [1, 1], seeds=[1, 2], options=options)[::-1]
    (alone,) = minimize_seeds(sphere, [0, 0], [1, 1], seeds=[2], options=options)
    np.testing.assert_array_equal(alone.x, forward[1].x)
    np.testing.assert_array_equal(forward[0].x, forward[2].x)
    np.testing.assert_array_equal(forward[1].x, backward[0].x)
    np.testing.assert_array_equal(forward[0].x, backward[1].x)
    assert forward[0].x.tolist() != forward[1].x.tolist()


def test_callback_stops_every_run_and_the_results_match_a_stopped_sequential_run():
    def sphere(x):
        return np.sum((x - 0.3) ** 2, axis=1)

    options = PSOOptions(n_iterations=50)
    results = minimize_seeds(
        sphere, [0, 0], [1, 1], seeds=[5, 6], options=options, callback=lambda n, s: n == 12
    )
    for result, seed in zip(results, [5, 6], strict=True):
        sequential = minimize(
            sphere, [0, 0], [1, 1], options=options, seed=seed, callback=lambda n, s: n == 12
        )
        _assert_same_result(result, sequential)
        assert result.nit == 12 and "stopped by callback at iteration 12" in result.message


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"seeds": []}, ValueError, "seeds must name at least one seed"),
        ({"seeds": [0, -1]}, ValueError, r"seeds\[1\] must be >= 0, got -1"),
        ({"seeds": [0, None]}, TypeError, r"seeds\[1\] must be an integer, got None"),
        ({"seeds": [0], "variant": "fast"}, ValueError, "variant must be one of"),
        ({"seeds": [0], "options": {"n_particles": 5}}, TypeError, "options must be a PSOOptions"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, error, message):
    with pytest.raises(error, match=message):
        minimize_seeds(lambda x: x.sum(axis=1), [0, 0], [1, 1], **kwargs)


def test_wall_time_is_the_share_of_the_joint_run():
    results = minimize_seeds(
        lambda x: x.sum(axis=1), [0, 0], [1, 1], seeds=[0, 1, 2], options=PSOOptions()
    )
    shares = {r.wall_time_s for r in results}
    assert len(shares) == 1 and shares.pop() > 0.0
