"""Inverse kinematics of one point in plain floats: ``delta-ocp ik`` without NumPy.

The same arm equation, root, assembly-mode test and joint-range test as
:func:`.kinematics.inverse_kinematics`, with the same messages, in ``math`` on three
floats. Importing NumPy costs about three times the rest of the command (0.15 s of
0.2 s on a 2-core machine), so the one-point command must not need it. Tests compare
the two implementations on thousands of points, every error included.
"""

from __future__ import annotations

import math

from ..errors import DeltaOCPError, JointLimitError, UnreachablePointError
from .arm_equation import (
    DEGENERATE_TOLERANCE,
    PAPER_ASSEMBLY,
    PAPER_BRANCH,
    arm_frame_coefficients,
    beyond_reach_message,
    check_assembly,
    check_branch,
    joint_limit_message,
    not_finite_message,
    reach_mm,
    shape_message,
    unreachable_arm_message,
    wrong_assembly_message,
)
from .geometry import PAPER_GEOMETRY, DeltaGeometry

__all__ = ["point_inverse_kinematics"]


def point_inverse_kinematics(
    point_mm,
    geometry: DeltaGeometry = PAPER_GEOMETRY,
    *,
    branch: int = PAPER_BRANCH,
    check_limits: bool = True,
    assembly: int | None = PAPER_ASSEMBLY,
) -> tuple[float, float, float]:
    """Return the three joint angles (rad) of one point (x, y, z) in mm.

    Parameters and errors as :func:`delta_ocp.inverse_kinematics` for a (3,) point.
    """
    check_branch(branch)
    check_assembly(assembly)
    point = _as_point(point_mm)
    if max(abs(v) for v in point) > reach_mm(geometry):  # before any square can overflow
        raise UnreachablePointError(beyond_reach_message(point, geometry))
    x, y, z = point
    angles = []
    for arm, phi in enumerate(geometry.arm_angles_rad):
        a, b, c = arm_frame_coefficients(x, y, z, geometry, phi, math.cos, math.sin)
        discriminant = a * a + b * b - c * c
        if not discriminant >= 0.0:  # a NaN too
            raise UnreachablePointError(unreachable_arm_message(point, arm, c, geometry))
        angles.append(_half_angle_root(a, b, c, math.sqrt(discriminant), branch))
    if assembly is not None and _on_wrong_side(point, angles, geometry, assembly):
        raise UnreachablePointError(wrong_assembly_message(point, assembly))
    if check_limits:
        low, high = geometry.joint_limits_rad
        for joint, angle in enumerate(angles):
            if angle < low or angle > high:
                raise JointLimitError(joint_limit_message(joint, angle, 0, geometry))
    return tuple(angles)


def _as_point(value) -> list[float]:
    try:
        point = [float(v) for v in value]
    except (TypeError, ValueError) as exc:
        raise DeltaOCPError(f"points_mm must be 3 numbers, got {value!r}") from exc
    if len(point) != 3:
        raise DeltaOCPError(shape_message("points_mm", (len(point),)))
    if not all(math.isfinite(v) for v in point):
        raise DeltaOCPError(not_finite_message("points_mm", 0, point))
    return point


def _half_angle_root(a: float, b: float, c: float, sqrt_disc: float, branch: int) -> float:
    """theta = 2 atan(t), t from the form that adds like signs (see ``half_angle_root``)."""
    if branch * b >= 0.0:
        t = _divide(b + branch * sqrt_disc, c + a)
    else:
        t = _divide(c - a, b - branch * sqrt_disc)
    return 2.0 * math.atan(t)


def _divide(numerator: float, denominator: float) -> float:
    """IEEE division, as NumPy does it: x / 0 is +-inf and 0 / 0 is NaN, not an error."""
    if denominator != 0.0:
        return numerator / denominator
    if numerator == 0.0 or math.isnan(numerator):
        return math.nan
    return math.copysign(math.inf, numerator) * math.copysign(1.0, denominator)


def _on_wrong_side(point, angles, geometry: DeltaGeometry, assembly: int) -> bool:
    """The point lies beyond the shifted elbows' plane on the other mode's side."""
    l1 = geometry.upper_arm_mm
    centres = []
    for angle, phi in zip(angles, geometry.arm_angles_rad, strict=True):
        radial = geometry.base_radius_mm - geometry.effector_radius_mm + l1 * math.cos(angle)
        centres.append((radial * math.cos(phi), radial * math.sin(phi), l1 * math.sin(angle)))
    first, second, third = centres
    u = [second[i] - first[i] for i in range(3)]
    v = [third[i] - first[i] for i in range(3)]
    normal = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
    length = math.sqrt(sum(value * value for value in normal))
    if length <= DEGENERATE_TOLERANCE * reach_mm(geometry) ** 2:
        return False  # collinear elbows: no plane, both modes (as the NumPy path's 0 normal)
    orient = -1.0 if normal[2] < 0.0 else 1.0  # towards +z
    side = sum((point[i] - first[i]) * orient * normal[i] / length for i in range(3))
    return assembly * side < -DEGENERATE_TOLERANCE * reach_mm(geometry)
