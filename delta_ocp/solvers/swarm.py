"""The paper's PSO (and the standard baseline) on a segment-time problem.

The swarm minimises the total time with the exact checker's violation as its
constraint (joint range included), so a particle is feasible exactly when the
checker says so; the reported verdict is the registry's certificate.

Several seeds run as one swarm of swarms (:func:`solve_swarm_seeds`,
``pso.minimize_seeds``): ``problem.evaluate`` is row-wise, so each seed's run is its
one-by-one run bit for bit, and one evaluation of S x 20 time vectors costs far less
per vector than S evaluations of 20.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import numpy as np

import pso

from ..problem import SegmentTimeProblem
from ..result import OptimizationResult, RawSolution
from .registry import SolverSpec

__all__ = [
    "MAX_JOINT_ROWS",
    "PSO_ALIASES",
    "solve_pso",
    "solve_swarm",
    "solve_swarm_seeds",
    "swarm_objective",
    "swarm_spec",
]

#: Config spellings of PSOOptions fields.
PSO_ALIASES = {"particles": "n_particles", "iterations": "n_iterations"}
#: Time vectors per joint evaluation of several seeds: ``problem.evaluate`` costs less per
#: vector up to a few thousand vectors, then more again (its arrays leave the caches).
MAX_JOINT_ROWS = 2000


def swarm_objective(problem: SegmentTimeProblem):
    """Return ``objective(X (B, n)) -> (total_time_s (B,), violation (B,))`` for pso.minimize.

    The violation is the exact checker's max_violation clipped at 0, so a particle
    is feasible exactly when the checker says so.
    """

    def objective(times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        evaluation = problem.evaluate(times_s, unlimited_peaks=False)  # the check alone
        return evaluation.total_time_s, np.maximum(evaluation.check.max_violation, 0.0)

    return objective


def solve_swarm(
    problem: SegmentTimeProblem, options: pso.PSOOptions, seed: int, *, variant: str
) -> RawSolution:
    """Run ``pso.minimize`` (``variant`` "improved" or "standard") and return its raw answer."""
    run = pso.minimize(
        swarm_objective(problem),
        problem.lower_bounds_s,
        problem.upper_bounds_s,
        variant=variant,
        options=options,
        seed=seed,
    )
    return _raw_solution(problem, run)


def solve_swarm_seeds(
    problem: SegmentTimeProblem, options: pso.PSOOptions, seeds, *, variant: str
) -> list[RawSolution]:
    """Return ``[solve_swarm(problem, options, s) for s in seeds]``, the seeds run jointly.

    Seeds go in groups of up to :data:`MAX_JOINT_ROWS` particles per joint evaluation.
    """
    seeds = list(seeds)
    group = max(1, MAX_JOINT_ROWS // options.n_particles)
    objective = swarm_objective(problem)
    runs = []
    for first in range(0, len(seeds), group):
        runs += pso.minimize_seeds(
            objective,
            problem.lower_bounds_s,
            problem.upper_bounds_s,
            seeds=seeds[first : first + group],
            variant=variant,
            options=options,
        )
    return [_raw_solution(problem, run) for run in runs]


def _raw_solution(problem: SegmentTimeProblem, run: pso.PSOResult) -> RawSolution:
    return RawSolution.from_segment_times(
        problem,
        run.x,
        nit=run.nit,
        nfev=run.nfev,
        message=run.message,
        history={
            "best_fitness": run.history_best_fitness,
            "best_violation": run.history_best_violation,
            "feasible_fraction": run.history_feasible_fraction,
        },
        info={"options": dataclasses.asdict(run.options)},
    )


def swarm_spec(name: str, label: str, variant: str) -> SolverSpec:
    """Return the registry entry of a ``pso`` variant (options: :class:`pso.PSOOptions`)."""
    return SolverSpec(
        name=name,
        label=label,
        options_type=pso.PSOOptions,
        solve=partial(solve_swarm, variant=variant),
        solve_seeds=partial(solve_swarm_seeds, variant=variant),
        aliases=PSO_ALIASES,
        convergence_key="best_fitness",
    )


def solve_pso(
    problem: SegmentTimeProblem,
    *,
    variant: str = "improved",
    seed: int = 0,
    options: pso.PSOOptions | dict | None = None,
) -> OptimizationResult:
    """Return the certified PSO result (``delta_ocp.solve(problem, f"{variant}_pso")``)."""
    from .registry import solve

    return solve(problem, f"{variant}_pso", seed=seed, options=options)
