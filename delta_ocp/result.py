"""The records a solve produces: the solver's raw answer and the certified result.

A solver returns a :class:`RawSolution` (its motion and its own bookkeeping); the
registry certifies the motion and builds the :class:`OptimizationResult` (SciPy's
``OptimizeResult`` names) whose verdict is the certificate's, never the solver's.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

__all__ = ["OptimizationResult", "RawSolution", "SolverStatus"]


class SolverStatus(enum.Enum):
    """How a solve ended. Feasibility is always judged by the exact certificate."""

    SUCCESS = "success"  # certified feasible by the certificate
    INFEASIBLE = "infeasible"  # not certified, and the solver's verdict: no feasible answer
    NOT_CERTIFIED = "not_certified"  # not certified, infeasibility not shown either
    SOLVER_ERROR = "solver_error"  # the solver failed (exception, no motion)

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class RawSolution:
    """What a solver returns: its motion and its own records, no verdict.

    Attributes
    ----------
    trajectory : PiecewisePolynomial or None
        The motion (None when the solver produced none).
    x : ndarray
        The solver's decision vector (the segment times for segment-time solvers).
    segment_times_s : ndarray (n,) or None
        For segment-time solvers, the times checked against the problem's bounds.
    nit, nfev : int
        Iterations and objective evaluations (time vectors evaluated).
    message : str
    history : dict[str, ndarray]
    info : dict
    failed : bool
        The solver itself failed (exception, IPOPT error): status SOLVER_ERROR.
    infeasibility_proven : bool
        The solver's verdict that no feasible answer exists (IPOPT: every start's
        relaxation reported infeasible, a local test run from several starts, not a
        global proof): an uncertified answer is then INFEASIBLE, else NOT_CERTIFIED.
    key_points_mm : ndarray (n + 1, 3) or None
        Where the motion passes the key points when the solver may move some of them
        (a free via point): the certificate then checks the knots of these points
        (numeric IK); None means the task's own key points.
    """

    trajectory: object | None
    x: np.ndarray
    segment_times_s: np.ndarray | None = None
    nit: int = 0
    nfev: int = 0
    message: str = ""
    history: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    failed: bool = False
    infeasibility_proven: bool = False
    key_points_mm: np.ndarray | None = None

    @classmethod
    def from_segment_times(cls, problem, segment_times_s, **records) -> RawSolution:
        """Return the raw answer of a segment-time solver: the problem's spline at these times."""
        times = np.array(segment_times_s, dtype=float)
        return cls(problem.spline(times), times, times, **records)

    @classmethod
    def failure(cls, message: str, **records) -> RawSolution:
        """Return the raw answer of a solver that produced no motion."""
        return cls(trajectory=None, x=np.array([np.nan]), message=message, failed=True, **records)


@dataclass(frozen=True)
class OptimizationResult:
    """Certified result of one solve of a :class:`~delta_ocp.problem.SegmentTimeProblem`.

    Attributes
    ----------
    x : ndarray (n,)          the solver's decision vector (segment times, s)
    fun : float               total motion time, s
    success : bool            certified feasible by the exact certificate
    status : SolverStatus
    message : str
    nit : int                 iterations (PSO iterations, or IPOPT iterations summed)
    nfev : int                objective evaluations (time vectors evaluated)
    wall_time_s : float
    solver : str              the registry name, e.g. "improved_pso", "ipopt"
    seed : int | None
    velocity_ratio, acceleration_ratio, jerk_ratio : float   max peak / limit (NaN if unlimited)
    max_violation : float     the certificate's: max over the limits (rates, joint range)
    history : dict[str, ndarray]   convergence history (solver-specific keys)
    info : dict               solver-specific extras (IPOPT return status, starts...)
    certificate : Certificate or None   the full exact verdict (None: no motion)
    trajectory : PiecewisePolynomial or None   the motion certified
    segment_times_s : ndarray (n,) or None   the spline's segment times (None for answers
        that are motions of their own: the optimal control bound, TOPP-RA, Ruckig)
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
    certificate: object | None = field(default=None, repr=False)
    trajectory: object | None = field(default=None, repr=False)
    segment_times_s: np.ndarray | None = field(default=None, repr=False)
