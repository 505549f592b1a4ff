"""End-to-end tests of ``pso.minimize`` against problems with known minimisers."""

import dataclasses
import logging
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pso
from pso import PSOOptions, minimize

VARIANTS = ["improved", "standard"]
HANDLINGS = ["death_penalty", "graded"]
SEEDS = [0, 1, 2]


# --- problems with independent truths -----------------------------------------------------

SPHERE_CENTRE = np.array([2.5, -1.2, 3.3])
SPHERE_LOWER = np.array([1.0, -3.0, 2.0])  # shifted, asymmetric box around the centre
SPHERE_UPPER = np.array([4.0, 0.0, 5.0])


def sphere(x):
    return np.sum((x - SPHERE_CENTRE) ** 2, axis=1)


def rosenbrock(x):
    return 100.0 * (x[:, 1] - x[:, 0] ** 2) ** 2 + (1.0 - x[:, 0]) ** 2


def hyperbola(x):
    """min x0 + x1 s.t. x0 x1 >= 1: optimum 2 at (1, 1) (AM-GM)."""
    return x.sum(axis=1), np.maximum(0.0, 1.0 - x[:, 0] * x[:, 1])


DISK_CENTRE = np.array([7.0, 3.0])
DISK_RADIUS = 0.01


def tiny_disk(x):
    """min x0 + x1 in a disk of radius 0.01 in [0, 10]^2: feasible area fraction ~3e-6,
    so a 20-particle initial swarm is essentially never feasible. Optimum: the disk point
    furthest along -(1, 1), value 10 - 0.01 sqrt(2)."""
    dist = np.linalg.norm(x - DISK_CENTRE, axis=1)
    return x.sum(axis=1), np.maximum(0.0, dist - DISK_RADIUS)


# --- convergence --------------------------------------------------------------------------


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("seed", SEEDS)
def test_sphere_in_shifted_box(variant, seed):
    res = minimize(sphere, SPHERE_LOWER, SPHERE_UPPER, variant=variant, seed=seed)
    np.testing.assert_allclose(res.x, SPHERE_CENTRE, atol=1e-3, rtol=0)
    assert res.fun == pytest.approx(0.0, abs=1e-6)
    assert res.success and res.violation == 0.0
    assert res.nit == 200 and res.nfev == 20 * 201


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("bound_handling", ["absorb", "reflect"])
def test_minimiser_on_the_boundary(variant, bound_handling):
    # Centre outside the box in dimension 0: the constrained minimiser is its projection.
    centre = np.array([5.0, -1.0])
    res = minimize(
        lambda x: np.sum((x - centre) ** 2, axis=1),
        [0.0, -2.0],
        [1.0, 2.0],
        variant=variant,
        options=PSOOptions(bound_handling=bound_handling),
        seed=4,
    )
    np.testing.assert_allclose(res.x, [1.0, -1.0], atol=1e-3, rtol=0)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("seed", SEEDS)
def test_rosenbrock_2d(variant, seed):
    # With 30 particles x 500 iterations both variants reached (1, 1) to < 1e-7 on 20
    # trial seeds; 1e-4 leaves a wide margin. (The paper's 20 x 200 gives ~2e-2.)
    res = minimize(
        rosenbrock,
        [-2.0, -2.0],
        [2.0, 2.0],
        variant=variant,
        options=PSOOptions(n_particles=30, n_iterations=500),
        seed=seed,
    )
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-4, rtol=0)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("handling", HANDLINGS)
@pytest.mark.parametrize("seed", SEEDS)
def test_constrained_hyperbola(variant, handling, seed):
    res = minimize(
        hyperbola,
        [0.1, 0.1],
        [3.0, 3.0],
        variant=variant,
        options=PSOOptions(constraint_handling=handling),
        seed=seed,
    )
    assert res.success and res.violation == 0.0
    assert res.x[0] * res.x[1] >= 1.0  # truly feasible, no tolerance
    # The objective is flat to second order along the constraint (x + 1/x near 1), so
    # the value converges much faster than the position: 1e-3 in f, 5e-2 in x.
    assert res.fun == pytest.approx(2.0, abs=1e-3)
    assert res.fun == pytest.approx(res.x.sum(), abs=1e-12)  # fun is the raw objective
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=5e-2, rtol=0)


@pytest.mark.parametrize("variant", VARIANTS)
def test_graded_reaches_feasibility_from_infeasible_start(variant):
    opts = dict(n_particles=20, n_iterations=200)
    graded = minimize(
        tiny_disk,
        [0.0, 0.0],
        [10.0, 10.0],
        variant=variant,
        options=PSOOptions(constraint_handling="graded", **opts),
        seed=0,
    )
    assert graded.history_feasible_fraction[0] == 0.0  # nobody feasible at the start
    assert graded.success
    assert graded.history_feasible_fraction[-1] > 0.0
    assert graded.fun == pytest.approx(10.0 - DISK_RADIUS * np.sqrt(2.0), abs=1e-3)
    assert np.all(np.diff(graded.history_best_violation) <= 0.0)

    # The paper's death penalty gives every infeasible particle the same 1e6: all
    # comparisons tie, the bests never move, and the swarm does not find the disk.
    death = minimize(
        tiny_disk,
        [0.0, 0.0],
        [10.0, 10.0],
        variant=variant,
        options=PSOOptions(constraint_handling="death_penalty", **opts),
        seed=0,
    )
    assert not death.success
    assert "no feasible point found" in death.message
    np.testing.assert_array_equal(death.history_best_fitness, 1e6)


# --- reproducibility and history ----------------------------------------------------------

RESULT_ARRAYS = ("x", "history_best_fitness", "history_best_violation", "history_feasible_fraction")


@pytest.mark.parametrize("variant", VARIANTS)
def test_same_seed_bit_identical_different_seed_differs(variant):
    opts = PSOOptions(n_iterations=30, constraint_handling="graded")
    a, b, c = (
        minimize(hyperbola, [0.1, 0.1], [3.0, 3.0], variant=variant, options=opts, seed=s)
        for s in (7, 7, 8)
    )
    for name in RESULT_ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert (a.fun, a.violation, a.nit, a.nfev) == (b.fun, b.violation, b.nit, b.nfev)
    assert not np.array_equal(a.x, c.x)
    assert not np.array_equal(a.history_best_fitness, c.history_best_fitness)


def test_unseeded_run_records_a_replayable_seed():
    opts = PSOOptions(n_iterations=10)
    a = minimize(sphere, SPHERE_LOWER, SPHERE_UPPER, options=opts)
    assert isinstance(a.seed, int) and a.seed >= 0
    b = minimize(sphere, SPHERE_LOWER, SPHERE_UPPER, options=opts, seed=a.seed)
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("handling", HANDLINGS)
def test_history_lengths_and_monotone_best(variant, handling):
    n_iter = 40
    res = minimize(
        hyperbola,
        [0.1, 0.1],
        [3.0, 3.0],
        variant=variant,
        options=PSOOptions(n_iterations=n_iter, constraint_handling=handling),
        seed=3,
    )
    for name in RESULT_ARRAYS[1:]:
        assert getattr(res, name).shape == (n_iter + 1,)
    assert np.all((res.history_feasible_fraction >= 0) & (res.history_feasible_fraction <= 1))
    # Death penalty: handled fitness is the only key, so it never increases. Graded:
    # (violation, f) is lexicographically non-increasing, so f is monotone once feasible.
    feasible = res.history_best_violation == 0.0
    assert np.all(np.diff(res.history_best_violation) <= 0.0)
    assert np.all(np.diff(res.history_best_fitness[feasible]) <= 0.0)
    if handling == "death_penalty":
        assert np.all(np.diff(res.history_best_fitness) <= 0.0)
    assert res.history_best_fitness[-1] == res.fun


def test_unconstrained_history_non_increasing():
    res = minimize(rosenbrock, [-2.0, -2.0], [2.0, 2.0], variant="standard", seed=5)
    assert res.history_best_fitness.shape == (201,)
    assert np.all(np.diff(res.history_best_fitness) <= 0.0)
    np.testing.assert_array_equal(res.history_feasible_fraction, 1.0)


def test_objective_called_once_per_iteration_on_whole_swarm():
    calls = []

    def objective(x):
        calls.append(x.shape)
        return sphere(x)

    res = minimize(objective, SPHERE_LOWER, SPHERE_UPPER, options=PSOOptions(n_iterations=15))
    assert calls == [(20, 3)] * 16
    assert res.nfev == 20 * 16


def test_callback_can_stop_early_and_sees_states():
    seen = []

    def callback(iteration, state):
        seen.append((iteration, state.global_best_fitness))
        return iteration == 5

    res = minimize(sphere, SPHERE_LOWER, SPHERE_UPPER, seed=0, callback=callback)
    assert [i for i, _ in seen] == [1, 2, 3, 4, 5]
    assert res.nit == 5 and res.nfev == 20 * 6
    assert res.history_best_fitness.shape == (6,)
    assert res.message.startswith("stopped by callback at iteration 5")
    assert seen[-1][1] == res.fun


def test_objective_may_mutate_its_input_without_corrupting_the_swarm():
    def vandal(x):
        f = sphere(x)
        x[:] = 1e9  # must not leak into the swarm state
        return f

    clean = minimize(
        sphere, SPHERE_LOWER, SPHERE_UPPER, options=PSOOptions(n_iterations=20), seed=1
    )
    dirty = minimize(
        vandal, SPHERE_LOWER, SPHERE_UPPER, options=PSOOptions(n_iterations=20), seed=1
    )
    np.testing.assert_array_equal(clean.x, dirty.x)


def test_failed_evaluations_are_treated_as_infeasible():
    def sometimes_nan(x):
        f = sphere(x)
        return np.where(x[:, 0] > 3.5, np.nan, f)

    res = minimize(sometimes_nan, SPHERE_LOWER, SPHERE_UPPER, seed=2)
    assert res.success
    np.testing.assert_allclose(res.x, SPHERE_CENTRE, atol=1e-3, rtol=0)


def test_result_is_frozen():
    res = minimize(sphere, SPHERE_LOWER, SPHERE_UPPER, options=PSOOptions(n_iterations=2), seed=0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.fun = 0.0


# --- bad inputs ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        (dict(n_particles=1), ValueError, "n_particles must be >= 2, got 1"),
        (dict(n_particles=True), TypeError, "n_particles must be an integer, got True"),
        (dict(n_particles=2.5), TypeError, "n_particles must be an integer, got 2.5"),
        (dict(n_iterations=0), ValueError, "n_iterations must be >= 1, got 0"),
        (dict(w_max=0.3), ValueError, "w_min must be <= w_max=0.3, got 0.4"),
        (dict(standard_c2=-1.0), ValueError, "standard_c2 must be >= 0.0, got -1.0"),
        (dict(step_size=0.0), ValueError, "step_size must be > 0, got 0.0"),
        (
            dict(velocity_clamp_fraction=np.inf),
            ValueError,
            "velocity_clamp_fraction must be finite",
        ),
        (dict(bound_handling="wrap"), ValueError, "bound_handling must be one of"),
        (dict(constraint_handling="penalty"), ValueError, "constraint_handling must be one of"),
        (dict(infeasible_fitness=np.nan), ValueError, "infeasible_fitness must be finite"),
        (dict(feasibility_tol=-1e-9), ValueError, "feasibility_tol must be >= 0.0, got -1e-09"),
    ],
)
def test_bad_options_name_the_field(kwargs, error, message):
    with pytest.raises(error, match=re.escape(message)):
        PSOOptions(**kwargs)


@pytest.mark.parametrize(
    ("lower", "upper", "message"),
    [
        ([0.0, 2.0], [1.0, 1.0], r"lower must be < upper elementwise, violated at index 1"),
        ([0.0, 1.0], [1.0, 1.0], r"violated at index 1: lower=1.0, upper=1.0"),
        ([0.0], [1.0, 1.0], r"lower and upper must have the same shape, got \(1,\) and \(2,\)"),
        ([0.0, -np.inf], [1.0, 1.0], r"lower must be finite"),
        ([0.0, 0.0], [1.0, np.nan], r"upper must be finite"),
        ([[0.0]], [[1.0]], r"lower must be a non-empty 1-D array, got shape \(1, 1\)"),
        ([], [], r"lower must be a non-empty 1-D array, got shape \(0,\)"),
    ],
)
def test_bad_bounds_name_the_field(lower, upper, message):
    with pytest.raises(ValueError, match=message):
        minimize(sphere, lower, upper, seed=0)


def test_bad_objective_output_and_arguments():
    lo, hi = [0.0, 0.0], [1.0, 1.0]
    with pytest.raises(
        ValueError, match=r"must have shape \(20,\) for 20 particles, got \(20, 1\)"
    ):
        minimize(lambda x: x[:, :1], lo, hi, seed=0)
    with pytest.raises(ValueError, match=r"got \(\)"):
        minimize(lambda x: 1.0, lo, hi, seed=0)
    with pytest.raises(ValueError, match="violation must be >= 0"):
        minimize(lambda x: (x[:, 0], -np.ones(len(x))), lo, hi, seed=0)
    with pytest.raises(ValueError, match="variant must be one of"):
        minimize(rosenbrock, lo, hi, variant="fancy", seed=0)
    with pytest.raises(ValueError, match="seed must be >= 0, got -1"):
        minimize(rosenbrock, lo, hi, seed=-1)
    with pytest.raises(TypeError, match="options must be a PSOOptions, got dict"):
        minimize(rosenbrock, lo, hi, options={"n_particles": 5}, seed=0)


# --- package hygiene ----------------------------------------------------------------------


def test_pso_never_imports_delta_ocp():
    code = "import sys, pso; sys.exit(any(m.split('.')[0] == 'delta_ocp' for m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
    for source in Path(pso.__file__).parent.glob("*.py"):
        assert "import delta_ocp" not in source.read_text()
        assert "from delta_ocp" not in source.read_text()


def test_library_is_silent(capsys, caplog):
    assert any(isinstance(h, logging.NullHandler) for h in logging.getLogger("pso").handlers)
    with caplog.at_level(logging.WARNING, logger="pso"):
        minimize(sphere, SPHERE_LOWER, SPHERE_UPPER, options=PSOOptions(n_iterations=3), seed=0)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""
    assert caplog.records == []


def test_warns_when_death_penalty_is_below_feasible_values(caplog):
    with caplog.at_level(logging.WARNING, logger="pso"):
        minimize(
            lambda x: sphere(x) + 10.0,
            SPHERE_LOWER,
            SPHERE_UPPER,
            options=PSOOptions(n_iterations=2, infeasible_fitness=5.0),
            seed=0,
        )
    assert len(caplog.records) == 1
    assert "infeasible_fitness=5" in caplog.records[0].getMessage()


# --- the unchecked fast path against the validated public API -----------------------------


def _reference_minimize(objective, lower, upper, variant, options, seed):
    """The loop written the slow, fully checked way, as an independent reference.

    Every state goes through ``dataclasses.replace`` (copy + full validation), the schedule
    is called once per update, the best updates are written out with ``np.lexsort`` on the
    rule's two keys, and the histories are computed per iteration.
    """
    box = pso.Box(lower=lower, upper=upper)
    rule = options.constraint_rule()
    schedule = options.schedule(variant)
    b, n_iter = options.n_particles, options.n_iterations
    rng = np.random.default_rng(seed)
    v_max = pso.velocity_limit(box, options.velocity_clamp_fraction)
    x = pso.sample_positions(rng, box, b)
    v = pso.sample_velocities(rng, v_max, b)
    state = pso.init_swarm(x, v, pso.evaluate(objective, x), rule)

    def key(f, viol):
        return rule.rank_violation(viol), rule.handled_fitness(f, viol)

    def record(s):
        hist_f.append(float(rule.handled_fitness(s.global_best_fitness, s.global_best_violation)))
        hist_v.append(s.global_best_violation)
        hist_frac.append(float(np.mean(rule.feasible(s.violation))))

    hist_f, hist_v, hist_frac = [], [], []
    record(state)
    for n in range(n_iter):
        velocity = pso.compute_velocity(state, schedule(n, n_iter), rng, v_max)
        move = pso.compute_position(
            state.position,
            velocity,
            box,
            step_size=options.step_size,
            bound_handling=options.bound_handling,
        )
        ev = pso.evaluate(objective, move.position)
        state = dataclasses.replace(
            state,
            position=move.position,
            velocity=move.velocity,
            fitness=ev.fitness,
            violation=ev.violation,
        )
        (p_new, s_new), (p_old, s_old) = (
            key(ev.fitness, ev.violation),
            key(state.best_fitness, state.best_violation),
        )
        better = (p_new < p_old) | ((p_new == p_old) & (s_new < s_old))
        state = dataclasses.replace(
            state,
            best_position=np.where(better[:, None], state.position, state.best_position),
            best_fitness=np.where(better, state.fitness, state.best_fitness),
            best_violation=np.where(better, state.violation, state.best_violation),
        )
        p, s = key(state.best_fitness, state.best_violation)
        i = np.lexsort((s, p))[0]
        (pg,), (sg,) = key([state.global_best_fitness], [state.global_best_violation])
        if p[i] < pg or (p[i] == pg and s[i] < sg):
            state = dataclasses.replace(
                state,
                global_best_position=state.best_position[i],
                global_best_fitness=state.best_fitness[i],
                global_best_violation=state.best_violation[i],
            )
        record(state)
    return state, np.array(hist_f), np.array(hist_v), np.array(hist_frac)


def sometimes_failing_hyperbola(x):
    f, viol = hyperbola(x)
    return np.where(x[:, 0] > 2.5, np.nan, f), viol


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("handling", HANDLINGS)
@pytest.mark.parametrize("bound_handling", ["absorb", "reflect"])
def test_fast_loop_bit_identical_to_validated_reference(variant, handling, bound_handling):
    opts = PSOOptions(
        n_particles=12,
        n_iterations=60,
        constraint_handling=handling,
        bound_handling=bound_handling,
    )
    lo, hi = [0.1, 0.1], [3.0, 3.0]
    res = minimize(sometimes_failing_hyperbola, lo, hi, variant=variant, options=opts, seed=11)
    state, hist_f, hist_v, hist_frac = _reference_minimize(
        sometimes_failing_hyperbola, lo, hi, variant, opts, seed=11
    )
    np.testing.assert_array_equal(res.x, state.global_best_position)
    assert (res.fun, res.violation) == (state.global_best_fitness, state.global_best_violation)
    np.testing.assert_array_equal(res.history_best_fitness, hist_f)
    np.testing.assert_array_equal(res.history_best_violation, hist_v)
    np.testing.assert_array_equal(res.history_feasible_fraction, hist_frac)


def test_states_from_the_unchecked_path_pass_validation_and_stay_frozen():
    kept = []

    def callback(iteration, state):
        # Rebuilding through the public constructor re-runs every check of __post_init__.
        fields = {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}
        pso.SwarmState(**fields)
        for name, value in fields.items():
            if isinstance(value, np.ndarray):
                assert not value.flags.writeable, name
            else:
                assert type(value) is float, name
        kept.append((state, {k: np.copy(v) for k, v in fields.items()}))

    minimize(
        sometimes_failing_hyperbola,
        [0.1, 0.1],
        [3.0, 3.0],
        options=PSOOptions(n_iterations=25, bound_handling="reflect"),
        seed=0,
        callback=callback,
    )
    assert len(kept) == 25
    for state, snapshot in kept:  # later iterations never wrote into earlier states
        for name, value in snapshot.items():
            np.testing.assert_array_equal(getattr(state, name), value)


def test_box_that_would_overflow_float64_is_rejected():
    with pytest.raises(ValueError, match="box too large for float64"):
        minimize(sphere, [-1e308, 0.0], [1e308, 1.0], seed=0)
