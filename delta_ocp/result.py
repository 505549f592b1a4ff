"""The one result record every optimiser returns (SciPy's OptimizeResult names)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

__all__ = ["OptimizationResult", "SolverStatus"]


class SolverStatus(enum.Enum):
    """How a solve ended. Feasibility is always judged by the exact checker."""

    SUCCESS = "success"  # certified feasible (max_violation <= tolerance)
    INFEASIBLE = "infeasible"  # no certified-feasible point found (IPOPT: relaxation infeasible)
    NOT_CERTIFIED = "not_certified"  # no certified point, and infeasibility not shown either
    SOLVER_ERROR = "solver_error"  # the solver failed (exception, IPOPT error status)


@dataclass(frozen=True)
class OptimizationResult:
    """Result of one solve of a :class:`~delta_ocp.problem.SegmentTimeProblem`.

    Attributes
    ----------
    x : ndarray (n,)          segment times, s
    fun : float               total time, s
    success : bool            certified feasible by the exact checker
    status : SolverStatus
    message : str
    nit : int                 iterations (PSO iterations, or IPOPT iterations summed)
    nfev : int                objective evaluations (time vectors evaluated)
    wall_time_s : float
    solver : str              e.g. "improved_pso", "standard_pso", "ipopt"
    seed : int | None
    velocity_ratio, acceleration_ratio, jerk_ratio : float   max peak / limit (NaN if unlimited)
    max_violation : float     max ratio - 1 over limited orders; <= 0 feasible
    history : dict[str, ndarray]   convergence history (solver-specific keys)
    info : dict                solver-specific extras (IPOPT return status, starts...)
    """

    x: np.ndarray
    fun: float
    success: bool
    status: SolverStatus
    message: str
    nit: int
    nfev: int
    wall_time_s: float
    solver: str
    seed: int | None
    velocity_ratio: float
    acceleration_ratio: float
    jerk_ratio: float
    max_violation: float
    history: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict = field(default_factory=dict)
