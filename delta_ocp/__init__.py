"""delta_ocp: time-optimal trajectory planning for 3-DOF Delta robots.

Radians and seconds inside, millimetres for positions. The package is laid out
by concept:

- ``robot/``       geometry, numeric and CasADi kinematics
- ``tasks/``       the gate path through the key points
- ``trajectory/``  polynomial helpers, the piecewise-polynomial currency, the
  spline families and their coefficient system (NumPy and CasADi)
- ``check/``       limits, exact peaks, the one certificate, time scaling
- ``solvers/``     the registry and every solver (swarms, the segment-time NLP)
- ``problem.py``   the segment-time problem every solver takes
- ``result.py``    the certified result every solver returns

Names below are imported lazily on first use, so ``import delta_ocp`` stays cheap
(no CasADi NLP is built or imported until a solver needs it).
"""

from __future__ import annotations

import importlib

# The NullHandler of the library's logger is installed by delta_ocp._logging, on the
# first logger a module asks for: importing logging here would cost `delta-ocp ik` ~10 ms.

__version__ = "0.1.0"

#: Public name -> module that defines it.
_EXPORTS = {
    "DegreeSequenceError": "errors",
    "DeltaOCPError": "errors",
    "JointLimitError": "errors",
    "SingularityError": "errors",
    "UnreachablePointError": "errors",
    "DeltaGeometry": "robot.geometry",
    "PAPER_GEOMETRY": "robot.geometry",
    "PAPER_ASSEMBLY": "robot.kinematics",
    "PAPER_BRANCH": "robot.kinematics",
    "cartesian_velocity": "robot.kinematics",
    "forward_kinematics": "robot.kinematics",
    "inverse_kinematics": "robot.kinematics",
    "jacobian": "robot.kinematics",
    "joint_limit_violations": "robot.kinematics",
    "build_fk_function": "robot.kinematics_symbolic",
    "build_ik_function": "robot.kinematics_symbolic",
    "GatePath": "tasks.gate_path",
    "PAPER_KEY_POINTS_MM": "tasks.gate_path",
    "gate_path": "tasks.gate_path",
    "PiecewisePolynomial": "trajectory.piecewise",
    "JointSpline": "trajectory.spline",
    "fit_spline": "trajectory.spline",
    "DEFAULT_DEGREES": "trajectory.spline_system",
    "build_coefficient_function": "trajectory.spline_system",
    "solve_coefficients": "trajectory.spline_system",
    "spline_structure": "trajectory.spline_system",
    "SplineFamily": "trajectory.family",
    "spline_family": "trajectory.family",
    "SplinePeaks": "check.peaks",
    "exact_peaks": "check.peaks",
    "KinematicLimits": "check.limits",
    "LimitCheck": "check.limits",
    "check_limits": "check.limits",
    "violation_ratios": "check.limits",
    "FEASIBILITY_TOLERANCE": "check.certificate",
    "Certificate": "check.certificate",
    "certify": "check.certificate",
    "certify_by_scaling": "check.scaling",
    "SegmentTimeProblem": "problem",
    "SwarmEvaluation": "problem",
    "paper_problem": "problem",
    "OptimizationResult": "result",
    "SolverStatus": "result",
    "SOLVER_NAMES": "solvers.registry",
    "register": "solvers.registry",
    "solve": "solvers.registry",
    "solver_spec": "solvers.registry",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'delta_ocp' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
