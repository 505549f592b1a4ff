"""delta_ocp: time-optimal trajectory planning for 3-DOF Delta robots.

Public API (radians and seconds inside, millimetres for positions):

- geometry: :class:`DeltaGeometry`, :data:`PAPER_GEOMETRY`
- kinematics: :func:`inverse_kinematics`, :func:`forward_kinematics`, :func:`jacobian`,
  and their CasADi twins :func:`build_ik_function`, :func:`build_fk_function`
- path: :func:`gate_path`, :data:`PAPER_KEY_POINTS_MM`
- spline: :func:`fit_spline` -> :class:`JointSpline` (``.peaks()`` is the exact checker),
  :func:`solve_coefficients` (batched), :func:`build_coefficient_function` (CasADi)
- limits: :class:`KinematicLimits`, :func:`check_limits`, :func:`violation_ratios`
- optimisation: :class:`SegmentTimeProblem`, :func:`solve` (by solver name) ->
  :class:`OptimizationResult`
"""

import logging

from .errors import (
    DegreeSequenceError,
    DeltaOCPError,
    JointLimitError,
    SingularityError,
    UnreachablePointError,
)
from .geometry import PAPER_GEOMETRY, DeltaGeometry
from .kinematics import (
    PAPER_BRANCH,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    joint_limit_violations,
)
from .kinematics_symbolic import build_fk_function, build_ik_function
from .limits import KinematicLimits, LimitCheck, check_limits, violation_ratios
from .nlp import certify_by_scaling, solve_ipopt
from .path import PAPER_KEY_POINTS_MM, GatePath, gate_path
from .peaks import SplinePeaks, exact_peaks
from .problem import SegmentTimeProblem, SwarmEvaluation, paper_problem
from .result import OptimizationResult, SolverStatus
from .solvers import SOLVER_NAMES, solve
from .spline import JointSpline, fit_spline
from .spline_system import (
    DEFAULT_DEGREES,
    build_coefficient_function,
    solve_coefficients,
    spline_structure,
)
from .swarm import solve_pso

logging.getLogger(__name__).addHandler(logging.NullHandler())

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_DEGREES",
    "PAPER_BRANCH",
    "PAPER_GEOMETRY",
    "PAPER_KEY_POINTS_MM",
    "SOLVER_NAMES",
    "DegreeSequenceError",
    "DeltaGeometry",
    "DeltaOCPError",
    "GatePath",
    "JointLimitError",
    "JointSpline",
    "KinematicLimits",
    "LimitCheck",
    "OptimizationResult",
    "SegmentTimeProblem",
    "SingularityError",
    "SolverStatus",
    "SplinePeaks",
    "SwarmEvaluation",
    "UnreachablePointError",
    "build_coefficient_function",
    "build_fk_function",
    "build_ik_function",
    "certify_by_scaling",
    "check_limits",
    "exact_peaks",
    "fit_spline",
    "forward_kinematics",
    "gate_path",
    "inverse_kinematics",
    "jacobian",
    "joint_limit_violations",
    "paper_problem",
    "solve",
    "solve_coefficients",
    "solve_ipopt",
    "solve_pso",
    "spline_structure",
    "violation_ratios",
]
