"""One entry point for every segment-time solver, by name."""

from __future__ import annotations

from ..problem import SegmentTimeProblem
from ..result import OptimizationResult
from .swarm import PSO_SOLVERS, solve_pso

__all__ = ["SOLVER_NAMES", "solve"]

SOLVER_NAMES = (*PSO_SOLVERS, "ipopt")


def solve(
    problem: SegmentTimeProblem,
    solver: str,
    *,
    seed: int = 0,
    options: dict | None = None,
) -> OptimizationResult:
    """Return the result of ``solver`` ("improved_pso", "standard_pso", "ipopt") on ``problem``.

    ``options`` are the solver's own keyword options (PSOOptions fields for the
    swarms; keyword arguments of :func:`delta_ocp.nlp.solve_ipopt` for IPOPT).
    """
    if solver in PSO_SOLVERS:
        return solve_pso(problem, variant=PSO_SOLVERS[solver], seed=seed, options=options)
    if solver == "ipopt":
        from .segment_nlp.solve import solve_ipopt  # CasADi NLP build is deferred until asked for

        return solve_ipopt(problem, seed=seed, **(options or {}))
    raise ValueError(f"solver must be one of {', '.join(SOLVER_NAMES)}, got {solver!r}")
