"""Pure operators: sampling, velocity/position updates, bound handling, best updates."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from pso import (
    Box,
    Coefficients,
    ConstraintRule,
    Evaluation,
    SwarmState,
    compute_position,
    compute_velocity,
    evaluate,
    init_swarm,
    sample_positions,
    sample_velocities,
    update_global_best,
    update_personal_best,
    velocity_limit,
)

UNIT = Box(lower=[0.0], upper=[1.0])


def _state(position, fitness, violation=None, *, best_fitness=None, best_violation=None):
    position = np.asarray(position, dtype=float)
    fitness = np.asarray(fitness, dtype=float)
    violation = np.zeros_like(fitness) if violation is None else np.asarray(violation, float)
    best_fitness = fitness if best_fitness is None else np.asarray(best_fitness, float)
    best_violation = violation if best_violation is None else np.asarray(best_violation, float)
    return SwarmState(
        position=position,
        velocity=np.zeros_like(position),
        fitness=fitness,
        violation=violation,
        best_position=np.zeros_like(position),
        best_fitness=best_fitness,
        best_violation=best_violation,
        global_best_position=np.zeros(position.shape[1]),
        global_best_fitness=float(np.min(best_fitness)),
        global_best_violation=0.0,
    )


# --- sampling -----------------------------------------------------------------------------


def test_sampling_in_box_and_clamp():
    box = Box(lower=[-1.0, 10.0, 0.0], upper=[1.0, 10.1, 5.0])
    rng = np.random.default_rng(0)
    v_max = velocity_limit(box, 0.5)
    np.testing.assert_allclose(v_max, [1.0, 0.05, 2.5], rtol=1e-12)
    x = sample_positions(rng, box, 1000)
    v = sample_velocities(rng, v_max, 1000)
    assert x.shape == v.shape == (1000, 3)
    assert np.all(box.contains(x))
    assert np.all(np.abs(v) <= v_max)
    # Uniform: the sample mean of U(a, b) is (a + b)/2, std of the mean (b - a)/sqrt(12 n);
    # 5 sigma is a safe tolerance for a fixed seed.
    sigma = box.width / np.sqrt(12 * 1000)
    np.testing.assert_array_less(np.abs(x.mean(axis=0) - (box.lower + box.upper) / 2), 5 * sigma)
    np.testing.assert_array_less(np.abs(v.mean(axis=0)), 5 * 2 * v_max / np.sqrt(12 * 1000))


# --- velocity -----------------------------------------------------------------------------


def test_velocity_matches_eq17_with_same_draws():
    rng_data = np.random.default_rng(1)
    b, d = 5, 3
    x, v, p = (rng_data.normal(size=(b, d)) for _ in range(3))
    g = rng_data.normal(size=d)
    state = dataclasses.replace(
        _state(x, np.zeros(b)), velocity=v, best_position=p, global_best_position=g
    )
    coeffs = Coefficients(w=0.7, c1=1.3, c2=0.4)
    v_max = np.full(d, 1e9)  # no clamping here
    got = compute_velocity(state, coeffs, np.random.default_rng(42), v_max)
    draws = np.random.default_rng(42)
    r1, r2 = draws.random((b, d)), draws.random((b, d))
    expected = 0.7 * v + 1.3 * r1 * (p - x) + 0.4 * r2 * (g - x)
    np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-14)


def test_random_factors_are_per_particle_and_per_dimension():
    # w = 0, c2 = 0, P - X = 1 everywhere: V = r1 exposes the draw layout.
    b, d = 4, 6
    state = dataclasses.replace(
        _state(np.zeros((b, d)), np.zeros(b)), best_position=np.ones((b, d))
    )
    v = compute_velocity(
        state, Coefficients(w=0.0, c1=1.0, c2=0.0), np.random.default_rng(3), np.full(d, 2.0)
    )
    assert np.unique(v).size == b * d
    assert np.all((v >= 0) & (v < 1))


def test_velocity_clamped_per_dimension():
    state = dataclasses.replace(
        _state(np.zeros((3, 2)), np.zeros(3)),
        velocity=np.array([[10.0, -10.0], [0.1, 0.0], [-5.0, 5.0]]),
    )
    v_max = np.array([1.0, 0.5])
    v = compute_velocity(state, Coefficients(w=1.0, c1=0.0, c2=0.0), np.random.default_rng(), v_max)
    np.testing.assert_array_equal(v, [[1.0, -0.5], [0.1, 0.0], [-1.0, 0.5]])


# --- bound handling -----------------------------------------------------------------------


def test_absorb_clips_and_zeros_offending_component():
    box = Box(lower=[0.0, 0.0], upper=[1.0, 1.0])
    x = np.array([[0.9, 0.5], [0.1, 0.5], [0.5, 0.5]])
    v = np.array([[0.3, 0.1], [-0.3, -0.2], [0.2, 0.25]])
    move = compute_position(x, v, box, bound_handling="absorb")
    np.testing.assert_allclose(move.position, [[1.0, 0.6], [0.0, 0.3], [0.7, 0.75]], atol=1e-15)
    np.testing.assert_array_equal(move.velocity, [[0.0, 0.1], [0.0, -0.2], [0.2, 0.25]])


@pytest.mark.parametrize(
    ("x", "v", "x_new", "v_new"),
    [
        (0.9, 0.3, 0.8, -0.3),  # one mirror at the upper wall
        (0.1, -0.3, 0.2, 0.3),  # one mirror at the lower wall
        (0.5, 1.7, 0.2, 1.7),  # 0.5 -> 1 -> 0 -> 0.2: two mirrors, same direction
        (0.5, 2.7, 0.8, -2.7),  # three mirrors, reversed
        (0.5, 0.2, 0.7, 0.2),  # inside: untouched
    ],
)
def test_reflect_hand_computed(x, v, x_new, v_new):
    move = compute_position(np.array([[x]]), np.array([[v]]), UNIT, bound_handling="reflect")
    assert move.position[0, 0] == pytest.approx(x_new, abs=1e-12)
    assert move.velocity[0, 0] == v_new


def test_step_size_scales_the_move():
    move = compute_position(np.array([[0.2]]), np.array([[0.4]]), UNIT, step_size=0.5)
    assert move.position[0, 0] == pytest.approx(0.4, abs=1e-15)
    assert move.velocity[0, 0] == 0.4


@st.composite
def _swarm_in_box(draw):
    d = draw(st.integers(1, 4))
    b = draw(st.integers(1, 6))
    finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
    lower = draw(hnp.arrays(np.float64, d, elements=finite))
    width = draw(hnp.arrays(np.float64, d, elements=st.floats(1e-3, 1e3)))
    box = Box(lower=lower, upper=lower + width)
    unit = draw(hnp.arrays(np.float64, (b, d), elements=st.floats(0.0, 1.0)))
    position = np.clip(box.lower + unit * box.width, box.lower, box.upper)
    velocity = draw(hnp.arrays(np.float64, (b, d), elements=st.floats(-1e5, 1e5)))
    return box, position, velocity


@settings(max_examples=200, deadline=None, database=None)  # no .hypothesis writes
@given(
    data=_swarm_in_box(),
    step_size=st.floats(1e-3, 10.0),
    mode=st.sampled_from(["absorb", "reflect"]),
)
def test_positions_never_leave_the_box(data, step_size, mode):
    box, position, velocity = data
    move = compute_position(position, velocity, box, step_size=step_size, bound_handling=mode)
    assert np.all(move.position >= box.lower)
    assert np.all(move.position <= box.upper)
    # Both rules only ever zero or flip a velocity component, never change its size
    # otherwise; and inside moves are left alone.
    assert np.all((move.velocity == velocity) | (move.velocity == 0) | (move.velocity == -velocity))
    if mode == "reflect":
        np.testing.assert_array_equal(np.abs(move.velocity), np.abs(velocity))
    inside = np.all(
        (position + step_size * velocity >= box.lower)
        & (position + step_size * velocity <= box.upper),
        axis=1,
    )
    np.testing.assert_array_equal(move.velocity[inside], velocity[inside])


# --- constraint rule and best updates -----------------------------------------------------


def test_evaluate_sanitises_failures_and_checks_shapes():
    def objective(x):
        f = x[:, 0].copy()
        f[1] = np.nan
        return f, np.array([0.0, 0.0, np.nan])

    ev = evaluate(objective, np.array([[1.0], [2.0], [3.0]]))
    np.testing.assert_array_equal(ev.fitness, [1.0, np.inf, np.inf])
    np.testing.assert_array_equal(ev.violation, [0.0, np.inf, np.inf])
    with pytest.raises(ValueError, match=r"must have shape \(3,\) for 3 particles, got \(3, 1\)"):
        evaluate(lambda x: x, np.zeros((3, 1)))
    with pytest.raises(ValueError, match=r"violation must be >= 0.*-0.5 at particle 1"):
        evaluate(lambda x: (x[:, 0], np.array([0.0, -0.5, 0.0])), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="tuple of length 3"):
        evaluate(lambda x: (x[:, 0], x[:, 0], x[:, 0]), np.zeros((3, 1)))


def test_rules_rank_pairs_as_documented():
    f_new = np.array([5.0, 1.0, 9.0, 3.0])
    v_new = np.array([0.0, 0.2, 0.1, 0.5])
    f_old = np.array([9.0, 0.0, 0.0, 3.0])
    v_old = np.array([0.3, 0.0, 0.4, 0.5])
    graded = ConstraintRule(constraint_handling="graded")
    death = ConstraintRule(constraint_handling="death_penalty")
    # Deb: feasible beats infeasible; feasible-vs-infeasible never by f; smaller violation
    # wins among infeasible; exact tie keeps the reference.
    np.testing.assert_array_equal(
        graded.is_better(f_new, v_new, f_old, v_old), [True, False, True, False]
    )
    # Death penalty: infeasible -> 1e6, so infeasible-vs-infeasible is a tie (False).
    np.testing.assert_array_equal(
        death.is_better(f_new, v_new, f_old, v_old), [True, False, False, False]
    )
    np.testing.assert_array_equal(death.handled_fitness(f_new, v_new), [5.0, 1e6, 1e6, 1e6])
    assert graded.argbest([3.0, -1.0, 2.0, 0.0], [0.0, 0.1, 0.0, 0.0]) == 3
    assert graded.argbest([3.0, -1.0, 2.0], [0.2, 0.1, 0.3]) == 1
    assert death.argbest([3.0, -1.0, 2.0], [0.2, 0.1, 0.3]) == 0  # all tie at 1e6
    tol = ConstraintRule(constraint_handling="graded", feasibility_tol=1e-6)
    assert tol.argbest([2.0, 1.0], [0.0, 5e-7]) == 1  # within tolerance counts as feasible


def test_personal_best_updates_only_on_strict_improvement():
    state = _state(
        np.array([[1.0], [2.0], [3.0]]),
        fitness=[0.5, 2.0, 1.0],
        best_fitness=[1.0, 2.0, 0.0],
    )
    new = update_personal_best(state, ConstraintRule())
    np.testing.assert_array_equal(new.best_fitness, [0.5, 2.0, 0.0])
    np.testing.assert_array_equal(new.best_position, [[1.0], [0.0], [0.0]])  # tie kept old
    assert new.global_best_fitness == state.global_best_fitness  # untouched by this operator


def test_global_best_is_monotone_and_tracks_best_personal_best():
    rule = ConstraintRule(constraint_handling="graded")
    ev = Evaluation(fitness=np.array([3.0, 1.0, 2.0]), violation=np.array([0.0, 0.5, 0.0]))
    x = np.array([[0.0], [1.0], [2.0]])
    state = init_swarm(x, np.zeros_like(x), ev, rule)
    assert state.global_best_fitness == 2.0  # feasible f=2 beats infeasible f=1
    np.testing.assert_array_equal(state.global_best_position, [2.0])
    worse = dataclasses.replace(state, best_fitness=[9.0, 9.0, 9.0])  # bests from elsewhere
    assert update_global_best(worse, rule).global_best_fitness == 2.0
    better = dataclasses.replace(state, best_fitness=[3.0, 1.0, 1.5])
    assert update_global_best(better, rule).global_best_fitness == 1.5


def test_state_is_immutable_and_validated():
    state = _state(np.zeros((2, 1)), [0.0, 1.0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.fitness = np.zeros(2)
    with pytest.raises(ValueError, match="read-only"):
        state.position[0, 0] = 1.0
    with pytest.raises(ValueError, match=r"velocity must have shape \(2, 1\), got \(2, 2\)"):
        dataclasses.replace(state, velocity=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="violation must be >= 0"):
        dataclasses.replace(state, violation=[0.0, -1.0])
    with pytest.raises(ValueError, match="position must be finite"):
        dataclasses.replace(state, position=[[np.nan], [0.0]])


@pytest.mark.parametrize("handling", ["death_penalty", "graded"])
def test_sort_key_and_argbest_agree_with_the_array_comparison(handling):
    rule = ConstraintRule(constraint_handling=handling, feasibility_tol=1e-3)
    rng = np.random.default_rng(8)
    # Few distinct values, so that exact ties in both keys are frequent.
    f = rng.choice([-1.0, 0.0, 2.0, np.inf], size=400)
    v = rng.choice([0.0, 5e-4, 0.1, 0.3, np.inf], size=400)
    f_ref, v_ref = f[::-1].copy(), v[::-1].copy()
    better = rule.is_better(f, v, f_ref, v_ref)
    by_key = [
        rule.sort_key(a, b) < rule.sort_key(a_ref, b_ref)
        for a, b, a_ref, b_ref in zip(f, v, f_ref, v_ref, strict=True)
    ]
    np.testing.assert_array_equal(better, by_key)
    for start in range(0, 400, 20):
        fs, vs = f[start : start + 20], v[start : start + 20]
        keys = [rule.sort_key(a, b) for a, b in zip(fs, vs, strict=True)]
        # min() returns the first of equal minima: the lowest index, as argbest documents.
        assert rule.argbest(fs, vs) == keys.index(min(keys))


def test_death_penalty_argbest_never_picks_nan():
    rule = ConstraintRule()
    assert rule.argbest([np.nan, 2.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]) == 2
    assert rule.argbest([np.nan, 5.0], [0.0, 1.0]) == 1  # infeasible 1e6 beats NaN
