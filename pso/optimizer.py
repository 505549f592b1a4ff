"""Options record, result record and the single generic PSO loop :func:`minimize`."""

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pso._validation import check_choice, check_int, check_real
from pso.bounds import BOUND_HANDLINGS, BoundHandling, Box
from pso.constraints import (
    CONSTRAINT_HANDLINGS,
    ConstraintHandling,
    ConstraintRule,
    Objective,
    evaluate,
)
from pso.operators import (
    compute_position,
    compute_velocity,
    init_swarm,
    sample_positions,
    sample_velocities,
    update_global_best,
    update_personal_best,
    velocity_limit,
)
from pso.schedules import (
    Coefficients,
    ConstantSchedule,
    ImprovedSchedule,
    Schedule,
    coefficient_sequence,
)
from pso.state import SwarmState

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

Variant = Literal["improved", "standard"]
"""``"improved"``: Liu et al. (2020) time-varying ``w, c1, c2`` (:class:`ImprovedSchedule`).
``"standard"``: constant Clerc-Kennedy coefficients (:class:`ConstantSchedule`)."""

VARIANTS: tuple[str, ...] = get_args(Variant)

Callback = Callable[[int, SwarmState], bool | None]
"""``callback(iteration, state)`` after each iteration (1-based); return True to stop."""


#: Largest accepted swarm size and iteration count.
MAX_PARTICLES = 100_000
MAX_ITERATIONS = 1_000_000


@dataclass(frozen=True)
class PSOOptions:
    """Settings of :func:`minimize`. Defaults follow Liu et al. (2020) where it gives values.

    Parameters
    ----------
    n_particles : int, default 20
        Swarm size ``B >= 2`` (paper value).
    n_iterations : int, default 200
        Number of velocity/position updates ``N >= 1`` (paper value). The run makes
        ``B * (N + 1)`` objective evaluations (one initial swarm evaluation).
    w_max, w_min : float, default 0.9, 0.4
        Improved variant: inertia at ``n = 0`` and ``n = N``. Not given in the paper;
        the Shi & Eberhart (1998) linearly-decreasing range.
    standard_w, standard_c1, standard_c2 : float, default 0.7298, 1.49618, 1.49618
        Standard variant: constant inertia and learning factors (Clerc-Kennedy
        constriction values).
    step_size : float, default 1.0
        ``alpha`` of the position update ``X <- X + alpha V`` (paper Eq. (18)). Not given
        in the paper; 1.0 is the canonical PSO position update.
    velocity_clamp_fraction : float, default 0.5
        Velocity clamp as a fraction of each dimension's box width:
        ``|V_j| <= fraction * (upper_j - lower_j)``. The paper states a velocity range
        "[-2, 2]" without unit; read literally in seconds it would be 20x the whole
        0.1 s box of its time variables, i.e. no clamp at all, and a single absolute value
        cannot fit dimensions of different scales. Half the width is a common choice
        (particles cross the box in no fewer than two steps).
    bound_handling : {"absorb", "reflect"}, default "absorb"
        See :data:`pso.bounds.BoundHandling`. Absorb (clip and zero the velocity
        component) keeps boundary optima reachable; the paper does not specify a rule.
    constraint_handling : {"death_penalty", "graded"}, default "death_penalty"
        See :mod:`pso.constraints`. Death penalty is the paper's Step 4 rule; graded is
        Deb's feasibility-first comparison.
    infeasible_fitness : float, default 1e6
        Handled fitness of infeasible particles under the death penalty. Must exceed all
        feasible objective values (a warning is logged otherwise).
    feasibility_tol : float, default 0.0
        A particle is feasible when its violation is ``<= feasibility_tol``.
    """

    n_particles: int = 20
    n_iterations: int = 200
    w_max: float = 0.9
    w_min: float = 0.4
    standard_w: float = 0.7298
    standard_c1: float = 1.49618
    standard_c2: float = 1.49618
    step_size: float = 1.0
    velocity_clamp_fraction: float = 0.5
    bound_handling: BoundHandling = "absorb"
    constraint_handling: ConstraintHandling = "death_penalty"
    infeasible_fitness: float = 1e6
    feasibility_tol: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        # Upper caps keep a typo from allocating gigabytes or running for days.
        set_(
            self,
            "n_particles",
            check_int("n_particles", self.n_particles, minimum=2, maximum=MAX_PARTICLES),
        )
        set_(
            self,
            "n_iterations",
            check_int("n_iterations", self.n_iterations, minimum=1, maximum=MAX_ITERATIONS),
        )
        set_(self, "w_max", check_real("w_max", self.w_max))
        set_(self, "w_min", check_real("w_min", self.w_min, minimum=0.0))
        if self.w_min > self.w_max:
            raise ValueError(f"w_min must be <= w_max={self.w_max}, got {self.w_min}")
        set_(self, "standard_w", check_real("standard_w", self.standard_w))
        set_(self, "standard_c1", check_real("standard_c1", self.standard_c1, minimum=0.0))
        set_(self, "standard_c2", check_real("standard_c2", self.standard_c2, minimum=0.0))
        set_(self, "step_size", check_real("step_size", self.step_size, strictly_positive=True))
        set_(
            self,
            "velocity_clamp_fraction",
            check_real(
                "velocity_clamp_fraction", self.velocity_clamp_fraction, strictly_positive=True
            ),
        )
        check_choice("bound_handling", self.bound_handling, BOUND_HANDLINGS)
        check_choice("constraint_handling", self.constraint_handling, CONSTRAINT_HANDLINGS)
        set_(self, "infeasible_fitness", check_real("infeasible_fitness", self.infeasible_fitness))
        set_(
            self,
            "feasibility_tol",
            check_real("feasibility_tol", self.feasibility_tol, minimum=0.0),
        )

    def schedule(self, variant: Variant) -> Schedule:
        """Coefficient schedule of ``variant`` built from these options."""
        check_choice("variant", variant, VARIANTS)
        if variant == "improved":
            return ImprovedSchedule(w_max=self.w_max, w_min=self.w_min)
        return ConstantSchedule(w=self.standard_w, c1=self.standard_c1, c2=self.standard_c2)

    def constraint_rule(self) -> ConstraintRule:
        """The :class:`ConstraintRule` described by these options."""
        return ConstraintRule(
            constraint_handling=self.constraint_handling,
            infeasible_fitness=self.infeasible_fitness,
            feasibility_tol=self.feasibility_tol,
        )


@dataclass(frozen=True, eq=False)
class PSOResult:
    """Outcome of :func:`minimize` (field names follow ``scipy.optimize.OptimizeResult``).

    Parameters
    ----------
    x : ndarray, shape (d,)
        Global best position.
    fun : float
        Raw objective value at ``x`` (``+inf`` if its evaluation failed).
    violation : float
        Constraint violation at ``x``.
    success : bool
        True when ``x`` is feasible (``violation <= feasibility_tol``).
    message : str
        Why the run stopped and whether a feasible point was found.
    nit : int
        Iterations (velocity/position updates) performed.
    nfev : int
        Objective evaluations, counted per particle: ``n_particles * (nit + 1)``.
    seed : int
        Seed of ``numpy.random.default_rng``; passing it again reproduces the run.
    variant : {"improved", "standard"}
    options : PSOOptions
    history_best_fitness : ndarray, shape (nit + 1,)
        Handled fitness of the global best after the initial evaluation and after each
        iteration. Non-increasing under ``"death_penalty"``; under ``"graded"`` it is the
        raw ``f`` of the best, which is non-increasing once the best is feasible (before
        that the violation is what decreases).
    history_best_violation : ndarray, shape (nit + 1,)
        Violation of the global best at the same instants.
    history_feasible_fraction : ndarray, shape (nit + 1,)
        Fraction of the swarm's *current* particles that are feasible.
    wall_time_s : float
        Wall-clock duration of the run.
    """

    x: FloatArray
    fun: float
    violation: float
    success: bool
    message: str
    nit: int
    nfev: int
    seed: int
    variant: Variant
    options: PSOOptions
    history_best_fitness: FloatArray
    history_best_violation: FloatArray
    history_feasible_fraction: FloatArray
    wall_time_s: float


def minimize(
    objective: Objective,
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    variant: Variant = "improved",
    options: PSOOptions | None = None,
    seed: int | None = None,
    callback: Callback | None = None,
) -> PSOResult:
    """Minimise a vectorised objective over the box ``lower <= x <= upper`` with PSO.

    Parameters
    ----------
    objective : callable
        ``objective(X)`` with ``X`` of shape ``(B, d)`` returns ``f`` of shape ``(B,)`` or
        ``(f, violation)``, both ``(B,)``, ``violation >= 0`` and 0 meaning feasible.
        Called once per iteration on the whole swarm.
    lower, upper : array_like, shape (d,)
        Finite box bounds, ``lower < upper`` elementwise.
    variant : {"improved", "standard"}, default "improved"
        Coefficient schedule; both use the same operators and loop.
    options : PSOOptions, optional
        Defaults to ``PSOOptions()``.
    seed : int, optional
        Seed for ``numpy.random.default_rng``, the only source of randomness. If None a
        fresh seed is drawn from OS entropy and recorded in the result.
    callback : callable, optional
        ``callback(iteration, state)`` after each iteration ``1..N``; returning True stops
        the run early.

    Returns
    -------
    PSOResult

    Raises
    ------
    ValueError, TypeError
        On invalid bounds, options, seed or objective output (message names the field).
    """
    options = PSOOptions() if options is None else options
    if not isinstance(options, PSOOptions):
        raise TypeError(f"options must be a PSOOptions, got {type(options).__name__}")
    check_choice("variant", variant, VARIANTS)
    if seed is None:
        # Record a concrete seed so that even an unseeded run can be replayed.
        seed = int(np.random.SeedSequence().entropy % (2**63))
    seed = check_int("seed", seed, minimum=0)
    box = Box(lower=lower, upper=upper)
    schedule = options.schedule(variant)
    rule = options.constraint_rule()
    n_particles, n_iterations = options.n_particles, options.n_iterations

    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    with np.errstate(over="ignore"):  # an overflowing width is reported by check_no_overflow
        v_max = velocity_limit(box, options.velocity_clamp_fraction)
    logger.debug(
        "PSO start: variant=%s, d=%d, B=%d, N=%d, seed=%d",
        variant,
        box.dimension,
        n_particles,
        n_iterations,
        seed,
    )

    # Everything that does not change between iterations is computed and checked once here;
    # the loop then builds its states without re-validating them (see SwarmState._evolve).
    coefficients = coefficient_sequence(schedule, n_iterations)
    check_no_overflow(box, v_max, options.step_size, coefficients)

    position = sample_positions(rng, box, n_particles)
    velocity = sample_velocities(rng, v_max, n_particles)
    evaluation = evaluate(objective, position)
    state = init_swarm(position, velocity, evaluation, rule)
    feasible = rule.feasible(evaluation.violation)
    warned = warn_if_penalty_too_small(rule, evaluation.fitness, feasible, False)

    # Raw global-best values and feasible counts per instant; converted once after the loop.
    best_fitness = [state.global_best_fitness]
    best_violation = [state.global_best_violation]
    feasible_count = [int(np.count_nonzero(feasible))]
    nit = 0
    stopped = False
    for n in range(n_iterations):
        velocity = compute_velocity(state, coefficients[n], rng, v_max)
        move = compute_position(
            state.position,
            velocity,
            box,
            step_size=options.step_size,
            bound_handling=options.bound_handling,
        )
        evaluation = evaluate(objective, move.position)
        # Valid by construction: the move is finite and inside the box (check_no_overflow)
        # and evaluate() returns fresh, sanitised (B,) arrays.
        state = state._evolve(
            position=move.position,
            velocity=move.velocity,
            fitness=evaluation.fitness,
            violation=evaluation.violation,
        )
        state = update_global_best(update_personal_best(state, rule), rule)
        nit = n + 1
        feasible = rule.feasible(evaluation.violation)
        warned = warn_if_penalty_too_small(rule, evaluation.fitness, feasible, warned)
        best_fitness.append(state.global_best_fitness)
        best_violation.append(state.global_best_violation)
        feasible_count.append(int(np.count_nonzero(feasible)))
        if callback is not None and callback(nit, state):
            stopped = True
            break

    history_best_violation = np.asarray(best_violation)
    history_best_fitness = rule.handled_fitness(np.asarray(best_fitness), history_best_violation)
    success = bool(rule.feasible(state.global_best_violation))
    message = outcome_message(nit, stopped, success, state.global_best_violation)
    wall_time_s = time.perf_counter() - start
    logger.debug("PSO end: %s; fun=%.6g; %.3f s", message, state.global_best_fitness, wall_time_s)
    return PSOResult(
        x=state.global_best_position.copy(),
        fun=state.global_best_fitness,
        violation=state.global_best_violation,
        success=success,
        message=message,
        nit=nit,
        nfev=n_particles * (nit + 1),
        seed=seed,
        variant=variant,
        options=options,
        history_best_fitness=history_best_fitness,
        history_best_violation=history_best_violation,
        history_feasible_fraction=np.asarray(feasible_count) / n_particles,
        wall_time_s=wall_time_s,
    )


def outcome_message(nit: int, stopped: bool, success: bool, best_violation: float) -> str:
    """``PSOResult.message``: why the run stopped and whether a feasible point was found."""
    reason = (
        f"stopped by callback at iteration {nit}"
        if stopped
        else "maximum number of iterations reached"
    )
    found = (
        "feasible best found"
        if success
        else f"no feasible point found (best violation {best_violation:.3g})"
    )
    return f"{reason}; {found}"


def check_no_overflow(
    box: Box, v_max: FloatArray, step_size: float, coefficients: list[Coefficients]
) -> None:
    """Raise if a velocity or position update could overflow float64 in this box.

    The loop relies on every velocity and position staying finite without checking them
    each iteration. Bounds on the terms of Eq. (17)-(18): ``|w V| <= |w| v_max``,
    ``|c r (P - X)| <= c * width`` and ``|X + alpha V| <= |lower| + |upper| + alpha v_max``.
    """
    w_max = max(abs(c.w) for c in coefficients)
    c_max = max(c.c1 for c in coefficients) + max(c.c2 for c in coefficients)
    with np.errstate(over="ignore"):
        velocity_bound = w_max * v_max + abs(c_max) * box.width
        position_bound = np.abs(box.lower) + np.abs(box.upper) + step_size * v_max
    if not (np.all(np.isfinite(velocity_bound)) and np.all(np.isfinite(position_bound))):
        raise ValueError(
            "box too large for float64: lower, upper, step_size and the coefficients make "
            f"velocity or position updates overflow (lower={box.lower.tolist()}, "
            f"upper={box.upper.tolist()}, step_size={step_size!r})"
        )


def warn_if_penalty_too_small(
    rule: ConstraintRule, fitness: FloatArray, feasible: NDArray[np.bool_], already_warned: bool
) -> bool:
    """Log once if a feasible value reaches the death-penalty level (ranking breaks)."""
    if already_warned or rule.constraint_handling != "death_penalty":
        return already_warned
    if (feasible & (fitness >= rule.infeasible_fitness)).any():
        logger.warning(
            "feasible objective values >= infeasible_fitness=%g: the death penalty cannot "
            "rank them above infeasible points; raise infeasible_fitness",
            rule.infeasible_fitness,
        )
        return True
    return False
