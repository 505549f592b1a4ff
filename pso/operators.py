"""Pure PSO operators: each takes arrays/records and returns new ones, nothing is mutated.

Randomness enters only through an explicit ``numpy.random.Generator`` argument, and each
operator draws a fixed number of variates in a fixed order, so a seeded run is
bit-reproducible. All operators are vectorised over particles.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pso._validation import check_choice, check_int, check_real
from pso.bounds import BOUND_HANDLINGS, BoundHandling, Box
from pso.constraints import ConstraintRule, Evaluation
from pso.schedules import Coefficients
from pso.state import SwarmState

FloatArray = NDArray[np.float64]


def velocity_limit(box: Box, fraction: float) -> FloatArray:
    """Per-dimension velocity clamp ``fraction * (upper - lower)``, shape (d,)."""
    return check_real("velocity_clamp_fraction", fraction, strictly_positive=True) * box.width


def sample_positions(rng: np.random.Generator, box: Box, n_particles: int) -> FloatArray:
    """Initial positions, i.i.d. uniform in the box.

    Returns
    -------
    ndarray, shape (n_particles, d)
    """
    n = check_int("n_particles", n_particles, minimum=1)
    x = box.lower + rng.random((n, box.dimension)) * box.width
    # lower + r*width can round one ulp past upper; keep the "never outside" invariant.
    return np.minimum(x, box.upper)


def sample_velocities(rng: np.random.Generator, v_max: FloatArray, n_particles: int) -> FloatArray:
    """Initial velocities, i.i.d. uniform in ``[-v_max, v_max]`` per dimension.

    Parameters
    ----------
    v_max : ndarray, shape (d,)
        Velocity clamp, see :func:`velocity_limit`.

    Returns
    -------
    ndarray, shape (n_particles, d)
    """
    n = check_int("n_particles", n_particles, minimum=1)
    v_max = np.asarray(v_max, dtype=np.float64)
    return (2.0 * rng.random((n, v_max.shape[0])) - 1.0) * v_max


def init_swarm(
    position: FloatArray,
    velocity: FloatArray,
    evaluation: Evaluation,
    rule: ConstraintRule,
) -> SwarmState:
    """Swarm state after the initial evaluation: personal bests are the start points.

    Parameters
    ----------
    position, velocity : ndarray, shape (B, d)
    evaluation : Evaluation
        Objective output at ``position``.
    rule : ConstraintRule
        Used to pick the initial global best.
    """
    i = rule.argbest(evaluation.fitness, evaluation.violation)
    return SwarmState(
        position=position,
        velocity=velocity,
        fitness=evaluation.fitness,
        violation=evaluation.violation,
        best_position=position,
        best_fitness=evaluation.fitness,
        best_violation=evaluation.violation,
        global_best_position=position[i],
        global_best_fitness=evaluation.fitness[i],
        global_best_violation=evaluation.violation[i],
    )


def compute_velocity(
    state: SwarmState,
    coefficients: Coefficients,
    rng: np.random.Generator,
    v_max: FloatArray,
) -> FloatArray:
    """Velocity update, paper Eq. (17), followed by the velocity clamp.

    ``V <- clip(w V + c1 r1 (P - X) + c2 r2 (G - X), -v_max, v_max)`` with ``r1, r2``
    drawn i.i.d. U(0, 1) per particle *and* per dimension, as one ``(2, B, d)`` draw with
    ``r1 = draw[0]`` (the same variates as two ``(B, d)`` draws, ``r1`` first).

    Parameters
    ----------
    state : SwarmState
        Supplies ``X`` (position), ``V`` (velocity), ``P`` (best_position) and
        ``G`` (global_best_position).
    coefficients : Coefficients
        ``w, c1, c2`` of this iteration.
    rng : numpy.random.Generator
    v_max : ndarray, shape (d,)

    Returns
    -------
    ndarray, shape (B, d)
    """
    # One (2, B, d) draw is the same stream as two consecutive (B, d) draws, r1 first.
    r1, r2 = rng.random((2, *state.position.shape))
    return velocity_update(
        state.position,
        state.velocity,
        state.best_position,
        state.global_best_position,
        r1,
        r2,
        coefficients,
        v_max,
    )


def velocity_update(
    position: FloatArray,
    velocity: FloatArray,
    best_position: FloatArray,
    global_best_position: FloatArray,
    r1: FloatArray,
    r2: FloatArray,
    coefficients: Coefficients,
    v_max: FloatArray,
) -> FloatArray:
    """Eq. (17) and the clamp on given variates: the arithmetic of :func:`compute_velocity`.

    Elementwise, so any stack of swarms (..., B, d) with the global bests broadcast as
    (..., 1, d) gets, swarm by swarm, the very bits of a single-swarm update
    (:func:`pso.minimize_seeds` relies on it).
    """
    v = coefficients.w * velocity
    v += coefficients.c1 * r1 * (best_position - position)
    v += coefficients.c2 * r2 * (global_best_position - position)
    # minimum/maximum: same values as np.clip for finite input, at a fraction of its cost.
    return np.minimum(np.maximum(v, -v_max, out=v), v_max, out=v)


@dataclass(frozen=True, eq=False)
class Move:
    """Result of a position update: both arrays change at the bounds.

    Parameters
    ----------
    position : ndarray, shape (B, d)
        New positions, inside the box.
    velocity : ndarray, shape (B, d)
        Velocities after bound handling (zeroed or reversed components at the walls).
    """

    position: FloatArray
    velocity: FloatArray


def compute_position(
    position: FloatArray,
    velocity: FloatArray,
    box: Box,
    *,
    step_size: float = 1.0,
    bound_handling: BoundHandling = "absorb",
) -> Move:
    """Position update, paper Eq. (18) ``X <- X + alpha V``, then bound handling.

    Parameters
    ----------
    position : ndarray, shape (B, d)
        Current positions, inside the box.
    velocity : ndarray, shape (B, d)
        Velocities from :func:`compute_velocity`.
    box : Box
    step_size : float, default 1.0
        ``alpha`` of Eq. (18), ``> 0``.
    bound_handling : {"absorb", "reflect"}, default "absorb"
        See :data:`pso.bounds.BoundHandling`.

    Returns
    -------
    Move
        Positions satisfy ``lower <= x <= upper`` exactly.
    """
    alpha = check_real("step_size", step_size, strictly_positive=True)
    check_choice("bound_handling", bound_handling, BOUND_HANDLINGS)
    lo, hi = box.lower, box.upper
    x = position + alpha * velocity
    if bound_handling == "absorb":
        clipped = np.minimum(np.maximum(x, lo), hi)
        # For finite x, clipping changes a coordinate exactly when it is outside the box.
        return Move(position=clipped, velocity=np.where(clipped != x, 0.0, velocity))
    outside = (x < lo) | (x > hi)

    # Reflect: unfold the overshoot on a period-2*width sawtooth. s = (x - lo)/width has
    # k = floor(s) wall crossings; an odd k means the particle ends up travelling the other
    # way, i.e. mirrored position and reversed velocity.
    width = box.width
    s = (x - lo) / width
    k = np.floor(s)
    frac = s - k
    odd = np.mod(k, 2.0) == 1.0
    folded = lo + np.where(odd, 1.0 - frac, frac) * width
    new_x = np.where(outside, folded, x)
    new_v = np.where(outside & odd, -velocity, velocity)
    # The affine map can round one ulp past a bound; the invariant is exact containment.
    return Move(position=np.minimum(np.maximum(new_x, lo), hi), velocity=new_v)


def update_personal_best(state: SwarmState, rule: ConstraintRule) -> SwarmState:
    """Replace each personal best by the current position where that is strictly better.

    Parameters
    ----------
    state : SwarmState
        With ``position, fitness, violation`` already at the new positions.
    rule : ConstraintRule
        Comparison used (handled fitness, and violation for ``"graded"``).

    Returns
    -------
    SwarmState
        Only ``best_position, best_fitness, best_violation`` differ. Built without
        re-validation: each new field picks elementwise between two valid fields.
    """
    better = rule.is_better(
        state.fitness, state.violation, state.best_fitness, state.best_violation
    )
    return state._evolve(
        best_position=np.where(better[:, None], state.position, state.best_position),
        best_fitness=np.where(better, state.fitness, state.best_fitness),
        best_violation=np.where(better, state.violation, state.best_violation),
    )


def update_global_best(state: SwarmState, rule: ConstraintRule) -> SwarmState:
    """Move the global best to the best personal best if that is strictly better.

    Keeping the incumbent on ties makes the global best monotone under the rule even if
    personal bests are supplied from elsewhere.

    Returns
    -------
    SwarmState
        Only the ``global_best_*`` fields differ (the same state is returned when the
        incumbent is kept). Built without re-validation: the new values are copied from
        the valid personal bests.
    """
    i = rule.argbest(state.best_fitness, state.best_violation)
    fitness, violation = float(state.best_fitness[i]), float(state.best_violation[i])
    if not rule.sort_key(fitness, violation) < rule.sort_key(
        state.global_best_fitness, state.global_best_violation
    ):
        return state
    return state._evolve(
        global_best_position=state.best_position[i].copy(),
        global_best_fitness=fitness,
        global_best_violation=violation,
    )
