"""Several seeded runs of :func:`pso.minimize` advanced in lockstep: one swarm of swarms.

A vectorised objective often costs far less per row on many rows than on a few (NumPy's
per-call overhead dominates small batches), so running S seeds one after the other
pays that overhead S times per iteration. :func:`minimize_seeds` keeps the S swarms
stacked as ``(S, B, d)`` arrays and calls the objective once per iteration on all
``S * B`` positions.

Each seed keeps its own ``numpy.random.Generator`` and draws exactly the variates
:func:`pso.minimize` draws, in the same order; every update is elementwise (the same
operators, :func:`pso.operators.velocity_update` and :func:`pso.compute_position`) and
the best updates compare the same keys. So seed ``s``'s positions, velocities, bests
and histories are those of ``minimize(seed=s)`` bit for bit, **provided the objective
is row-wise**: a row's value depends on that row only, not on the rows evaluated with
it (true of elementwise NumPy code and of matrix products whose per-column arithmetic
does not depend on the number of columns).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pso._validation import check_choice, check_int
from pso.bounds import Box
from pso.constraints import ConstraintRule, Objective, evaluate
from pso.operators import (
    compute_position,
    sample_positions,
    sample_velocities,
    velocity_limit,
    velocity_update,
)
from pso.optimizer import (
    VARIANTS,
    PSOOptions,
    PSOResult,
    Variant,
    check_no_overflow,
    outcome_message,
    warn_if_penalty_too_small,
)
from pso.schedules import Coefficients, coefficient_sequence
from pso.state import SwarmState

__all__ = ["LockstepCallback", "minimize_seeds"]

FloatArray = NDArray[np.float64]

LockstepCallback = Callable[[int, tuple[SwarmState, ...]], bool | None]
"""``callback(iteration, states)`` after each iteration (1-based), one state per seed in
the order given; return True to stop every run."""


@dataclass(eq=False)
class _Stack:
    """The S swarms' arrays: positions etc. (S, B, d), per-particle values (S, B), bests (S,)."""

    position: FloatArray
    velocity: FloatArray
    fitness: FloatArray
    violation: FloatArray
    best_position: FloatArray
    best_fitness: FloatArray
    best_violation: FloatArray
    global_best_position: FloatArray
    global_best_fitness: FloatArray
    global_best_violation: FloatArray

    def state(self, s: int) -> SwarmState:
        """Seed ``s``'s swarm as a validated :class:`SwarmState` (copies)."""
        return SwarmState(
            position=self.position[s],
            velocity=self.velocity[s],
            fitness=self.fitness[s],
            violation=self.violation[s],
            best_position=self.best_position[s],
            best_fitness=self.best_fitness[s],
            best_violation=self.best_violation[s],
            global_best_position=self.global_best_position[s],
            global_best_fitness=float(self.global_best_fitness[s]),
            global_best_violation=float(self.global_best_violation[s]),
        )


def minimize_seeds(
    objective: Objective,
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    seeds: Sequence[int],
    variant: Variant = "improved",
    options: PSOOptions | None = None,
    callback: LockstepCallback | None = None,
) -> list[PSOResult]:
    """Return ``[minimize(objective, lower, upper, seed=s, ...) for s in seeds]``, run together.

    Parameters
    ----------
    objective : callable
        As for :func:`pso.minimize`, and row-wise (see the module docstring); called once
        per iteration on ``len(seeds) * n_particles`` positions, seed by seed in order.
    lower, upper, variant, options
        As for :func:`pso.minimize`.
    seeds : sequence of int
        One run per seed (``>= 0``); a seed may not be left to chance here.
    callback : callable, optional
        ``callback(iteration, states)`` (see :data:`LockstepCallback`).

    Returns
    -------
    list of PSOResult
        One per seed, in order. ``wall_time_s`` is each run's share of the joint run
        (the joint wall time divided by the number of seeds).
    """
    options = PSOOptions() if options is None else options
    if not isinstance(options, PSOOptions):
        raise TypeError(f"options must be a PSOOptions, got {type(options).__name__}")
    check_choice("variant", variant, VARIANTS)
    seeds = [check_int(f"seeds[{i}]", seed, minimum=0) for i, seed in enumerate(seeds)]
    if not seeds:
        raise ValueError("seeds must name at least one seed, got none")
    box = Box(lower=lower, upper=upper)
    rule = options.constraint_rule()
    n_iterations = options.n_iterations

    start = time.perf_counter()
    generators = [np.random.default_rng(seed) for seed in seeds]
    with np.errstate(over="ignore"):  # an overflowing width is reported by check_no_overflow
        v_max = velocity_limit(box, options.velocity_clamp_fraction)
    coefficients = coefficient_sequence(options.schedule(variant), n_iterations)
    check_no_overflow(box, v_max, options.step_size, coefficients)

    stack = _initial_stack(objective, generators, box, v_max, options.n_particles, rule)
    warned = warn_if_penalty_too_small(
        rule, stack.fitness, rule.feasible(stack.violation), already_warned=False
    )
    history = _History(rule)
    history.record(stack)
    draws = np.empty((len(seeds), 2, *stack.position.shape[1:]))
    nit, stopped = 0, False
    for n in range(n_iterations):
        _step(stack, objective, generators, draws, coefficients[n], box, v_max, options, rule)
        nit = n + 1
        feasible = rule.feasible(stack.violation)
        warned = warn_if_penalty_too_small(rule, stack.fitness, feasible, warned)
        history.record(stack)
        if callback is not None and callback(nit, tuple(map(stack.state, range(len(seeds))))):
            stopped = True
            break
    share_s = (time.perf_counter() - start) / len(seeds)
    return _results(stack, history, seeds, nit, stopped, variant, options, share_s)


def _initial_stack(
    objective: Objective,
    generators: list[np.random.Generator],
    box: Box,
    v_max: FloatArray,
    n_particles: int,
    rule: ConstraintRule,
) -> _Stack:
    """Each seed samples positions then velocities (minimize's order); one joint evaluation."""
    samples = [
        (sample_positions(rng, box, n_particles), sample_velocities(rng, v_max, n_particles))
        for rng in generators
    ]
    position = np.stack([x for x, _ in samples])
    velocity = np.stack([v for _, v in samples])
    fitness, violation = _evaluate_stacked(objective, position)
    best = rule.argbest_rows(fitness, violation)
    rows = np.arange(len(generators))
    return _Stack(
        position=position,
        velocity=velocity,
        fitness=fitness,
        violation=violation,
        best_position=position,
        best_fitness=fitness,
        best_violation=violation,
        global_best_position=position[rows, best],
        global_best_fitness=fitness[rows, best],
        global_best_violation=violation[rows, best],
    )


def _evaluate_stacked(objective: Objective, position: FloatArray) -> tuple[FloatArray, FloatArray]:
    """One :func:`pso.evaluate` call on the (S * B, d) rows; values reshaped to (S, B)."""
    n_seeds, n_particles, dimension = position.shape
    evaluation = evaluate(objective, position.reshape(n_seeds * n_particles, dimension))
    shape = (n_seeds, n_particles)
    return evaluation.fitness.reshape(shape), evaluation.violation.reshape(shape)


def _step(
    stack: _Stack,
    objective: Objective,
    generators: list[np.random.Generator],
    draws: FloatArray,
    coefficients: Coefficients,
    box: Box,
    v_max: FloatArray,
    options: PSOOptions,
    rule: ConstraintRule,
) -> None:
    """One iteration of every swarm, in place: the steps of minimize's loop body."""
    for rng, out in zip(generators, draws, strict=True):
        rng.random(out=out)  # the (2, B, d) draw of compute_velocity: r1 then r2
    velocity = velocity_update(
        stack.position,
        stack.velocity,
        stack.best_position,
        stack.global_best_position[:, None, :],
        draws[:, 0],
        draws[:, 1],
        coefficients,
        v_max,
    )
    move = compute_position(
        stack.position,
        velocity,
        box,
        step_size=options.step_size,
        bound_handling=options.bound_handling,
    )
    stack.position, stack.velocity = move.position, move.velocity
    stack.fitness, stack.violation = _evaluate_stacked(objective, move.position)
    # update_personal_best, swarm by swarm.
    better = rule.is_better(
        stack.fitness, stack.violation, stack.best_fitness, stack.best_violation
    )
    stack.best_position = np.where(better[..., None], stack.position, stack.best_position)
    stack.best_fitness = np.where(better, stack.fitness, stack.best_fitness)
    stack.best_violation = np.where(better, stack.violation, stack.best_violation)
    # update_global_best: the best personal best replaces the incumbent only if strictly
    # better (is_better on the pairs is the tuple order of ConstraintRule.sort_key).
    rows = np.arange(len(generators))
    best = rule.argbest_rows(stack.best_fitness, stack.best_violation)
    fitness, violation = stack.best_fitness[rows, best], stack.best_violation[rows, best]
    moves = rule.is_better(
        fitness, violation, stack.global_best_fitness, stack.global_best_violation
    )
    stack.global_best_position = np.where(
        moves[:, None], stack.best_position[rows, best], stack.global_best_position
    )
    stack.global_best_fitness = np.where(moves, fitness, stack.global_best_fitness)
    stack.global_best_violation = np.where(moves, violation, stack.global_best_violation)


class _History:
    """Global-best values and feasible counts of every seed at every instant."""

    def __init__(self, rule: ConstraintRule) -> None:
        self.rule = rule
        self.rows: list[tuple[FloatArray, FloatArray, NDArray[np.intp]]] = []

    def record(self, stack: _Stack) -> None:
        feasible_count = np.count_nonzero(self.rule.feasible(stack.violation), axis=1)
        self.rows.append((stack.global_best_fitness, stack.global_best_violation, feasible_count))

    def columns(self) -> tuple[FloatArray, FloatArray, NDArray[np.intp]]:
        """(best fitness, best violation, feasible count), each (instants, S)."""
        fitness, violation, count = (np.array(column) for column in zip(*self.rows, strict=True))
        return fitness, violation, count


def _results(
    stack: _Stack,
    history: _History,
    seeds: list[int],
    nit: int,
    stopped: bool,
    variant: Variant,
    options: PSOOptions,
    wall_time_s: float,
) -> list[PSOResult]:
    """One :class:`PSOResult` per seed, field for field what minimize returns."""
    rule = history.rule
    fitness, violation, feasible_count = history.columns()
    handled = rule.handled_fitness(fitness, violation)
    results = []
    for i, seed in enumerate(seeds):
        best_violation = float(stack.global_best_violation[i])
        success = bool(rule.feasible(best_violation))
        results.append(
            PSOResult(
                x=stack.global_best_position[i].copy(),
                fun=float(stack.global_best_fitness[i]),
                violation=best_violation,
                success=success,
                message=outcome_message(nit, stopped, success, best_violation),
                nit=nit,
                nfev=options.n_particles * (nit + 1),
                seed=seed,
                variant=variant,
                options=options,
                history_best_fitness=handled[:, i].copy(),
                history_best_violation=violation[:, i].copy(),
                history_feasible_fraction=feasible_count[:, i] / options.n_particles,
                wall_time_s=wall_time_s,
            )
        )
    return results
