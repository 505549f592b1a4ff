"""Symbolic Delta kinematics as named CasADi Functions (same equations as the numeric ones)."""

from __future__ import annotations

import casadi as ca

from ..errors import DeltaOCPError
from .arm_equation import PAPER_ASSEMBLY, PAPER_BRANCH, arm_frame_coefficients
from .geometry import PAPER_GEOMETRY, DeltaGeometry

__all__ = ["build_fk_function", "build_ik_function"]


def build_ik_function(
    geometry: DeltaGeometry = PAPER_GEOMETRY, *, branch: int = PAPER_BRANCH
) -> ca.Function:
    """Return ``inverse_kinematics(point_mm[3]) -> angles_rad[3]`` as a CasADi Function.

    It is the paper's half-angle solution (Eq. 8-9) with the numerically stable
    choice of root form; reachability is the caller's concern (the square root
    of a negative discriminant is NaN here, as in any symbolic expression).
    """
    if branch not in (1, -1):
        raise DeltaOCPError(f"branch must be +1 or -1, got {branch!r}")
    point = ca.SX.sym("point_mm", 3)
    angles = []
    for phi in geometry.arm_angles_rad:
        a, b, c = arm_frame_coefficients(
            point[0], point[1], point[2], geometry, phi, ca.cos, ca.sin
        )
        sqrt_disc = ca.sqrt(a * a + b * b - c * c)
        direct = (b + branch * sqrt_disc) / (c + a)
        stable = (c - a) / (b - branch * sqrt_disc)
        t = ca.if_else(branch * b >= 0, direct, stable)
        angles.append(2.0 * ca.atan(t))
    return ca.Function(
        "inverse_kinematics", [point], [ca.vertcat(*angles)], ["point_mm"], ["angles_rad"]
    )


def build_fk_function(
    geometry: DeltaGeometry = PAPER_GEOMETRY, *, assembly: int = PAPER_ASSEMBLY
) -> ca.Function:
    """Return ``forward_kinematics(angles_rad[3]) -> point_mm[3]`` as a CasADi Function.

    Closed-form three-sphere intersection on the ``assembly`` side of the elbows' plane,
    as the numeric one (degenerate poses give NaN here, as in any symbolic expression).
    """
    if assembly not in (1, -1):
        raise DeltaOCPError(f"assembly must be +1 or -1, got {assembly!r}")
    angles = ca.SX.sym("angles_rad", 3)
    l1 = geometry.upper_arm_mm
    centres = []
    for k, phi in enumerate(geometry.arm_angles_rad):
        radial = geometry.base_radius_mm - geometry.effector_radius_mm + l1 * ca.cos(angles[k])
        centres.append(
            ca.vertcat(radial * ca.cos(phi), radial * ca.sin(phi), l1 * ca.sin(angles[k]))
        )
    p1, p2, p3 = centres
    d12 = p2 - p1
    dist = ca.norm_2(d12)
    ex = d12 / dist
    d13 = p3 - p1
    normal = ca.cross(d12, d13)
    normal = normal / ca.norm_2(normal)
    normal = ca.if_else(normal[2] < 0, -normal, normal)  # the +z side, as the numeric FK
    ey = ca.cross(normal, ex)
    i = ca.dot(ex, d13)
    j = ca.dot(ey, d13)
    u = dist / 2.0
    v = (i * i + j * j - 2.0 * i * u) / (2.0 * j)
    w = assembly * ca.sqrt(geometry.lower_arm_mm**2 - u * u - v * v)
    point = p1 + u * ex + v * ey + w * normal
    return ca.Function("forward_kinematics", [angles], [point], ["angles_rad"], ["point_mm"])
