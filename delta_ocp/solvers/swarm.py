"""The paper's PSO (and the standard baseline) applied to a segment-time problem."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import pso

from ..problem import SegmentTimeProblem
from ..result import OptimizationResult, SolverStatus

__all__ = ["PSO_SOLVERS", "solve_pso", "swarm_objective"]

#: Solver name -> pso variant.
PSO_SOLVERS = {"improved_pso": "improved", "standard_pso": "standard"}


def swarm_objective(problem: SegmentTimeProblem):
    """Return ``objective(X (B, n)) -> (total_time_s (B,), violation (B,))`` for pso.minimize.

    The violation is the exact checker's max_violation clipped at 0, so a particle
    is feasible exactly when the checker says so.
    """

    def objective(times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        evaluation = problem.evaluate(times_s)
        return evaluation.total_time_s, np.maximum(evaluation.check.max_violation, 0.0)

    return objective


def solve_pso(
    problem: SegmentTimeProblem,
    *,
    variant: str = "improved",
    seed: int = 0,
    options: pso.PSOOptions | dict | None = None,
) -> OptimizationResult:
    """Return the PSO result, certified by the exact checker.

    Parameters
    ----------
    variant : {"improved", "standard"}
    seed : int
        Seed of the swarm's ``numpy.random.default_rng``.
    options : PSOOptions or dict of its fields, optional
    """
    if isinstance(options, dict):
        options = pso.PSOOptions(**options)
    start = time.perf_counter()
    run = pso.minimize(
        swarm_objective(problem),
        problem.lower_bounds_s,
        problem.upper_bounds_s,
        variant=variant,
        options=options,
        seed=seed,
    )
    wall_time_s = time.perf_counter() - start
    check = problem.evaluate(run.x[None]).check
    feasible = bool(check.feasible[0])
    if feasible:
        status = SolverStatus.SUCCESS
    else:
        status = SolverStatus.INFEASIBLE
    return OptimizationResult(
        x=np.array(run.x),
        fun=float(np.sum(run.x)),
        success=feasible,
        status=status,
        message=run.message,
        nit=run.nit,
        nfev=run.nfev,
        wall_time_s=wall_time_s,
        solver=f"{variant}_pso",
        seed=seed,
        velocity_ratio=float(check.velocity_ratio[0]),
        acceleration_ratio=float(check.acceleration_ratio[0]),
        jerk_ratio=float(check.jerk_ratio[0]),
        max_violation=float(check.max_violation[0]),
        history={
            "best_fitness": run.history_best_fitness,
            "best_violation": run.history_best_violation,
            "feasible_fraction": run.history_feasible_fraction,
        },
        info={"options": dataclasses.asdict(run.options)},
    )
