"""The one arm equation of Delta inverse kinematics, and what every solver of it says.

Three implementations solve it: NumPy over N points (:mod:`.kinematics`), CasADi
symbolically (:mod:`.kinematics_symbolic`) and plain floats for one point
(:mod:`.point_kinematics`, what ``delta-ocp ik`` uses). They share the equation's
coefficients, the conventions (branch, assembly mode, tolerances) and the error
messages from here. Nothing here imports NumPy: the one-point path must not pay for it.
"""

from __future__ import annotations

import math

from ..errors import DeltaOCPError
from .geometry import DeltaGeometry

__all__ = [
    "DEGENERATE_TOLERANCE",
    "PAPER_ASSEMBLY",
    "PAPER_BRANCH",
    "arm_frame_coefficients",
    "beyond_reach_message",
    "check_assembly",
    "check_branch",
    "joint_limit_message",
    "not_finite_message",
    "reach_mm",
    "shape_message",
    "unreachable_arm_message",
    "wrong_assembly_message",
]

#: Sign of the square root in the half-angle solution. +1 is the "elbow out"
#: assembly and is the one that reproduces the paper's Table 2.
PAPER_BRANCH = +1

#: Assembly mode: +1 puts the effector on the +z side of the plane through the three
#: shifted elbows (away from the base), the mode the paper's robot works in; -1 is its
#: mirror image in that plane. A robot cannot change mode without crossing a parallel
#: singularity, and IK cannot tell the two apart (both give the same joint angles), so
#: FK and IK both take it and IK rejects a point that only the other mode reaches.
PAPER_ASSEMBLY = +1

#: Relative tolerance (of the robot's size) under which FK's sphere centres count as
#: coincident or collinear, and a point as lying in the elbows' plane (either mode).
DEGENERATE_TOLERANCE = 1e-9


def check_branch(branch) -> None:
    if branch not in (1, -1):
        raise DeltaOCPError(f"branch must be +1 or -1, got {branch!r}")


def check_assembly(assembly) -> None:
    if assembly not in (1, -1, None):
        raise DeltaOCPError(f"assembly must be +1, -1 or None, got {assembly!r}")


def arm_frame_coefficients(x, y, z, geometry: DeltaGeometry, arm_angle_rad: float, cos, sin):
    """Return (a, b, c) of ``a cos(theta) + b sin(theta) = c`` for one arm.

    Written against ``cos``/``sin`` callables so that NumPy, CasADi and ``math`` share it.
    """
    c_phi, s_phi = cos(arm_angle_rad), sin(arm_angle_rad)
    x_arm = x * c_phi + y * s_phi
    y_arm = -x * s_phi + y * c_phi
    # Horizontal distance from the wrist to the shoulder axis, in the arm plane.
    offset = geometry.base_radius_mm - geometry.effector_radius_mm - x_arm
    l1, l2 = geometry.upper_arm_mm, geometry.lower_arm_mm
    a = 2.0 * offset * l1
    b = -2.0 * z * l1
    c = l2**2 - y_arm**2 - offset**2 - l1**2 - z**2
    return a, b, c


def reach_mm(geometry: DeltaGeometry) -> float:
    """Return an upper bound of |p| over every reachable point: R + L1 + L2 + r."""
    return (
        geometry.base_radius_mm
        + geometry.upper_arm_mm
        + geometry.lower_arm_mm
        + geometry.effector_radius_mm
    )


def shape_message(name: str, shape: tuple) -> str:
    return f"{name} must have shape (3,) or (N, 3), got {shape}"


def not_finite_message(name: str, index: int, values: list[float]) -> str:
    return f"{name}[{index}] is not finite: {values}"


def beyond_reach_message(point: list[float], geometry: DeltaGeometry) -> str:
    return (
        f"point {point} mm is unreachable: it is farther than "
        f"{reach_mm(geometry):g} mm (R + L1 + L2 + r) from the base centre"
    )


def unreachable_arm_message(point: list[float], arm: int, c: float, geometry: DeltaGeometry):
    """``arm`` counts from 0; ``c`` is the arm equation's right-hand side at the point."""
    # c > 0 means the rod is longer than any elbow-wrist distance: too close.
    where = "too close to" if c > 0.0 else "too far from"
    return (
        f"point {point} mm is unreachable by arm {arm + 1}: it is "
        f"{where} the shoulder for the {geometry.upper_arm_mm:g} mm upper and "
        f"{geometry.lower_arm_mm:g} mm lower arm"
    )


def wrong_assembly_message(point: list[float], assembly: int) -> str:
    other = "base side" if assembly > 0 else "far side"
    return (
        f"point {point} mm is unreachable in assembly mode {assembly:+d}: "
        f"it lies on the {other} of the elbows' plane (only the mirror assembly reaches it)"
    )


def joint_limit_message(joint: int, angle_rad: float, point_index: int, geometry) -> str:
    """``joint`` counts from 0; angle and range are printed in degrees, as configs give them."""
    low, high = (math.degrees(limit) for limit in geometry.joint_limits_rad)
    angle_deg = math.degrees(angle_rad)
    return (
        f"joint {joint + 1} angle {angle_deg:.4f} deg at point "
        f"index {point_index} is outside the joint range [{low:g}, {high:g}] deg"
    )
