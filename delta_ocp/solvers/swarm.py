"""The paper's PSO (and the standard baseline) on a segment-time problem.

The swarm minimises the total time with the exact checker's violation as its
constraint (joint range included), so a particle is feasible exactly when the
checker says so; the reported verdict is the registry's certificate.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import numpy as np

import pso

from ..problem import SegmentTimeProblem
from ..result import OptimizationResult, RawSolution
from .registry import SolverSpec

__all__ = ["PSO_ALIASES", "solve_pso", "solve_swarm", "swarm_objective", "swarm_spec"]

#: Config spellings of PSOOptions fields.
PSO_ALIASES = {"particles": "n_particles", "iterations": "n_iterations"}


def swarm_objective(problem: SegmentTimeProblem):
    """Return ``objective(X (B, n)) -> (total_time_s (B,), violation (B,))`` for pso.minimize.

    The violation is the exact checker's max_violation clipped at 0, so a particle
    is feasible exactly when the checker says so.
    """

    def objective(times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        evaluation = problem.evaluate(times_s)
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
