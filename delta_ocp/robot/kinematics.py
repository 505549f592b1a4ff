"""Numeric Delta kinematics (NumPy, vectorised over N points).

Inverse kinematics follows the reference paper's Eq. (1)-(9): for arm i the
point is rotated into the arm's plane, the rod-length condition becomes
``a cos(theta) + b sin(theta) = c`` and the tangent half-angle t = tan(theta/2)
turns it into the quadratic ``e1 t^2 + e2 t + e3 = 0``. The symbolic twin in
:mod:`delta_ocp.kinematics_symbolic` uses the same coefficient functions.
"""

from __future__ import annotations

import numpy as np

from ..errors import DeltaOCPError, JointLimitError, SingularityError, UnreachablePointError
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

__all__ = [
    "PAPER_ASSEMBLY",
    "PAPER_BRANCH",
    "cartesian_velocity",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "joint_limit_violations",
]

#: Jacobians whose condition number exceeds this are reported as singular.
SINGULAR_CONDITION_NUMBER = 1e8


def _as_triples(name: str, value) -> tuple[np.ndarray, bool]:
    """Return ``value`` as a finite (N, 3) float array and whether it was a single (3,)."""
    array = np.asarray(value, dtype=float)
    single = array.ndim == 1
    array = np.atleast_2d(array)
    if array.ndim != 2 or array.shape[1] != 3:
        raise DeltaOCPError(shape_message(name, np.shape(value)))
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0][0]
        raise DeltaOCPError(not_finite_message(name, int(bad), array[bad].tolist()))
    return array, single


def inverse_kinematics(
    points_mm,
    geometry: DeltaGeometry = PAPER_GEOMETRY,
    *,
    branch: int = PAPER_BRANCH,
    check_limits: bool = True,
    assembly: int | None = PAPER_ASSEMBLY,
) -> np.ndarray:
    """Return the joint angles in radians, shape (N, 3) (or (3,) for one point).

    Parameters
    ----------
    points_mm : array_like, shape (3,) or (N, 3)
        Effector-centre positions in the base frame, mm.
    geometry : DeltaGeometry
    branch : {+1, -1}
        Sign of the square root in the half-angle root (+1 reproduces the paper).
    check_limits : bool
        Raise :class:`JointLimitError` for an angle outside ``geometry.joint_limits_rad``.
        With False the angles are returned as they are; flag them with
        :func:`joint_limit_violations`.
    assembly : {+1, -1} or None
        Assembly mode the point must be reached in (see :data:`PAPER_ASSEMBLY`); None
        accepts either.

    Raises
    ------
    UnreachablePointError
        When an arm has no real root, or the point lies only in the other assembly
        mode, naming the point (and the arm).
    """
    check_branch(branch)
    check_assembly(assembly)
    points, single = _as_triples("points_mm", points_mm)
    _raise_beyond_reach(points, geometry)
    x, y, z = points.T
    angles = np.empty_like(points)
    for arm, phi in enumerate(geometry.arm_angles_rad):
        a, b, c = arm_frame_coefficients(x, y, z, geometry, phi, np.cos, np.sin)
        discriminant = a * a + b * b - c * c
        # "not >= 0" also catches a NaN, so no point can slip through unsolved.
        unreachable = ~(discriminant >= 0.0)
        if np.any(unreachable):
            bad = int(np.argmax(unreachable))
            message = unreachable_arm_message(points[bad].tolist(), arm, c[bad], geometry)
            raise UnreachablePointError(message)
        angles[:, arm] = half_angle_root(a, b, c, np.sqrt(discriminant), branch)
    if assembly is not None:
        _raise_on_assembly(points, angles, geometry, assembly)
    if check_limits:
        _raise_on_limits(angles, geometry)
    return angles[0] if single else angles


def _raise_beyond_reach(points: np.ndarray, geometry: DeltaGeometry) -> None:
    # Checked before any product: squares of coordinates near 1e154 overflow to inf and
    # the discriminant becomes inf - inf = NaN. max |coordinate| cannot overflow.
    beyond = np.max(np.abs(points), axis=1) > reach_mm(geometry)
    if np.any(beyond):
        bad = int(np.argmax(beyond))
        raise UnreachablePointError(beyond_reach_message(points[bad].tolist(), geometry))


def _raise_on_assembly(points, angles, geometry: DeltaGeometry, assembly: int) -> None:
    # A point in the elbows' plane (or with degenerate elbows) is in both modes.
    centres, normal, _ = _elbow_plane(angles, geometry)
    side = np.einsum("ij,ij->i", points - centres[:, 0], normal)
    wrong = assembly * side < -DEGENERATE_TOLERANCE * reach_mm(geometry)
    if np.any(wrong):
        bad = int(np.argmax(wrong))
        raise UnreachablePointError(wrong_assembly_message(points[bad].tolist(), assembly))


def half_angle_root(a, b, c, sqrt_disc, branch: int):
    """Return theta = 2 atan(t) for the chosen root of (c+a) t^2 - 2 b t + (c-a) = 0.

    The root t = (b + s*sqrt)/(c + a) equals (c - a)/(b - s*sqrt); the form whose
    numerator or denominator adds like signs is used, so no digits cancel.
    """
    numerator = b + branch * sqrt_disc
    other = b - branch * sqrt_disc
    use_direct = branch * b >= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(use_direct, numerator / (c + a), (c - a) / other)
    return 2.0 * np.arctan(t)


def joint_limit_violations(angles_rad, geometry: DeltaGeometry = PAPER_GEOMETRY) -> np.ndarray:
    """Return a boolean mask, same shape as ``angles_rad``, True where out of range."""
    angles = np.asarray(angles_rad, dtype=float)
    low, high = geometry.joint_limits_rad
    return (angles < low) | (angles > high)


def _raise_on_limits(angles: np.ndarray, geometry: DeltaGeometry) -> None:
    outside = joint_limit_violations(angles, geometry)
    if np.any(outside):
        point, joint = np.argwhere(outside)[0]
        angle = float(angles[point, joint])
        raise JointLimitError(joint_limit_message(int(joint), angle, int(point), geometry))


def elbow_centres_mm(angles_rad: np.ndarray, geometry: DeltaGeometry) -> np.ndarray:
    """Return, shape (N, 3 arms, 3), each arm's elbow shifted by -r towards the centre.

    The effector centre lies on the sphere of radius L2 about each shifted elbow.
    """
    l1 = geometry.upper_arm_mm
    radial = geometry.base_radius_mm - geometry.effector_radius_mm + l1 * np.cos(angles_rad)
    height = l1 * np.sin(angles_rad)
    phi = np.asarray(geometry.arm_angles_rad)
    return np.stack([radial * np.cos(phi), radial * np.sin(phi), height], axis=-1)


def _elbow_plane(angles: np.ndarray, geometry: DeltaGeometry):
    """Return (centres, unit normal towards +z, degenerate mask) of the shifted elbows.

    ``degenerate`` marks collinear centres (|normal| is twice their triangle's area):
    there the three spheres meet in a circle or not at all and FK has no isolated
    solution; the normal of such rows is 0.
    """
    centres = elbow_centres_mm(angles, geometry)
    normal = np.cross(centres[:, 1] - centres[:, 0], centres[:, 2] - centres[:, 0])
    length = np.linalg.norm(normal, axis=1)
    degenerate = length <= DEGENERATE_TOLERANCE * reach_mm(geometry) ** 2
    normal = normal / np.where(degenerate, np.inf, length)[:, None]
    # Orient towards +z; a vertical plane (z component 0) cannot occur inside the joint
    # range of a validated geometry (the elbows' projections are never collinear).
    normal = np.where(normal[:, 2:3] < 0.0, -normal, normal)
    return centres, normal, degenerate


def forward_kinematics(
    angles_rad, geometry: DeltaGeometry = PAPER_GEOMETRY, *, assembly: int = PAPER_ASSEMBLY
) -> np.ndarray:
    """Return the effector-centre position in mm, shape (N, 3) (or (3,) for one set).

    Closed form: intersection of the three spheres of radius L2 about the shifted
    elbows. The two intersections are mirror images in the elbows' plane; ``assembly``
    (+1, the paper's: the +z side, away from the base) picks one, the same mode that
    :func:`inverse_kinematics` accepts by default, so FK(IK(p)) = p.

    Raises
    ------
    UnreachablePointError
        When the spheres do not meet (no assembly closes).
    SingularityError
        When the sphere centres are collinear (FK has no isolated solution).
    """
    if assembly not in (1, -1):
        raise DeltaOCPError(f"assembly must be +1 or -1, got {assembly!r}")
    angles, single = _as_triples("angles_rad", angles_rad)
    centres, normal, degenerate = _elbow_plane(angles, geometry)
    if np.any(degenerate):
        bad = int(np.argmax(degenerate))
        raise SingularityError(
            f"joint angles {np.degrees(angles[bad]).round(6).tolist()} deg put the three "
            "shifted elbows on one line: forward kinematics is undefined there"
        )
    p1, p2, p3 = centres[:, 0], centres[:, 1], centres[:, 2]
    d12 = p2 - p1
    dist = np.linalg.norm(d12, axis=1)
    ex = d12 / dist[:, None]
    d13 = p3 - p1
    i = np.einsum("ij,ij->i", ex, d13)
    ey = np.cross(normal, ex)  # in-plane, towards p3's side of the p1-p2 line
    j = np.einsum("ij,ij->i", ey, d13)
    # Equal sphere radii make the radical-plane coordinates simple.
    u = dist / 2.0
    v = (i * i + j * j - 2.0 * i * u) / (2.0 * j)
    w_squared = geometry.lower_arm_mm**2 - u * u - v * v
    if np.any(w_squared < 0.0):
        bad = int(np.argmax(w_squared < 0.0))
        raise UnreachablePointError(
            f"joint angles {np.degrees(angles[bad]).round(6).tolist()} deg close no assembly: "
            "the three lower-arm spheres do not meet"
        )
    w = assembly * np.sqrt(w_squared)
    points = p1 + u[:, None] * ex + v[:, None] * ey + w[:, None] * normal
    return points[0] if single else points


def _rod_system(angles_rad, geometry: DeltaGeometry, assembly: int, points_mm):
    """Return (rods, J_theta, (adjugate, det)) of the loop closures |p - C_i(theta_i)|^2 = L2^2.

    ``rods`` (N, arm, xyz) are p - C_i and ``J_theta`` (N, arm) the closures' partial
    derivatives in theta_i: ``rods @ p_dot = -J_theta * theta_dot``; the rods' adjugate
    and determinants (:func:`_adjugate`) serve the singularity screen and a solve. Raises
    :class:`SingularityError` where ``rods`` (parallel singularity) or ``J_theta``
    (serial singularity) is numerically singular.
    """
    angles = np.atleast_2d(np.asarray(angles_rad, dtype=float))
    if points_mm is None:
        points = forward_kinematics(angles, geometry, assembly=assembly)
    else:
        points = np.atleast_2d(np.asarray(points_mm, dtype=float))
    centres = elbow_centres_mm(angles, geometry)
    rods = points[:, None, :] - centres  # (N, arm, xyz)
    l1 = geometry.upper_arm_mm
    phi = np.asarray(geometry.arm_angles_rad)
    d_centres = np.stack(
        [
            -l1 * np.sin(angles) * np.cos(phi),
            -l1 * np.sin(angles) * np.sin(phi),
            l1 * np.cos(angles),
        ],
        axis=-1,
    )
    j_theta = -np.einsum("nak,nak->na", rods, d_centres)
    adjugate = _adjugate(rods)
    cond_p = _condition_numbers(rods, adjugate)
    parallel = cond_p > SINGULAR_CONDITION_NUMBER
    # |J_theta_i| = L1 L2 |cos(angle between rod i and elbow i's velocity)|: compare with
    # L1 L2, not with the other arms, so that all three arms singular at once (e.g. all
    # fully stretched on the z axis, where J vanishes) is caught too.
    serial = np.abs(j_theta) < l1 * geometry.lower_arm_mm / SINGULAR_CONDITION_NUMBER
    if np.any(parallel) or np.any(serial):
        bad = int(np.argmax(parallel | np.any(serial, axis=1)))
        # Name the kind: a serial singularity (an arm's rod perpendicular to its elbow's
        # motion) is invisible in the rod matrix's condition number.
        if parallel[bad]:
            kind = f"parallel singularity, rod-matrix condition number {cond_p[bad]:.3g}"
        else:
            arms = (np.flatnonzero(serial[bad]) + 1).tolist()
            kind = f"serial singularity of arm(s) {arms}: the joint cannot move the effector"
        raise SingularityError(
            f"joint angles {np.degrees(angles[bad]).round(6).tolist()} deg are singular ({kind})"
        )
    return rods, j_theta, adjugate


def jacobian(
    angles_rad,
    geometry: DeltaGeometry = PAPER_GEOMETRY,
    *,
    assembly: int = PAPER_ASSEMBLY,
    points_mm=None,
) -> np.ndarray:
    """Return J (mm/rad), shape (N, 3, 3), with Cartesian velocity = J @ joint rates.

    From the loop closures |p - C_i(theta_i)|^2 = L2^2: ``J_p p_dot + J_theta theta_dot = 0``
    so ``J = -J_p^{-1} J_theta``. Raises :class:`SingularityError` where J_p (parallel
    singularity) or J_theta (serial singularity) is numerically singular.
    ``points_mm`` (N, 3), if given, must be ``forward_kinematics(angles_rad, geometry,
    assembly=assembly)``: a caller that has the points saves computing them again.
    """
    rods, j_theta, _ = _rod_system(angles_rad, geometry, assembly, points_mm)
    return -np.linalg.solve(rods, j_theta[:, :, None] * np.eye(3)[None])


def cartesian_velocity(
    angles_rad,
    rates_rad_s,
    geometry: DeltaGeometry = PAPER_GEOMETRY,
    *,
    assembly: int = PAPER_ASSEMBLY,
    points_mm=None,
) -> np.ndarray:
    """Return the effector velocity J(q) q' in mm/s, shape (N, 3), for joint rates q'.

    The same as ``jacobian(q) @ q'`` (and the same singularity errors) to rounding, at a
    fraction of the cost: the rod matrices are solved by their adjugate (Cramer's rule),
    which is accurate to about their condition number times the rounding unit, and
    :func:`_rod_system` has refused every matrix whose condition number exceeds
    :data:`SINGULAR_CONDITION_NUMBER`. ``points_mm`` as in :func:`jacobian`.
    """
    _, j_theta, (adjugate, det) = _rod_system(angles_rad, geometry, assembly, points_mm)
    rhs = j_theta * np.atleast_2d(np.asarray(rates_rad_s, dtype=float))
    rows = [sum(adjugate[3 * r + k] * rhs[:, k] for k in range(3)) for r in range(3)]
    return -np.stack(rows, axis=-1) / det[:, None]


def _adjugate(matrices: np.ndarray) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Return the adjugate's entries (row-major) and the determinants of (N, 3, 3) matrices.

    A^-1 = adj(A) / det(A).
    """
    (a, b, c), (d, e, f), (g, h, i) = ([matrices[:, r, k] for k in range(3)] for r in range(3))
    adjugate = (
        e * i - f * h, c * h - b * i, b * f - c * e,
        f * g - d * i, a * i - c * g, c * d - a * f,
        d * h - e * g, b * g - a * h, a * e - b * d,
    )  # fmt: skip
    return adjugate, a * adjugate[0] + b * adjugate[3] + c * adjugate[6]


def _frobenius_condition(matrices: np.ndarray, adjugate=None) -> np.ndarray:
    """Return |A|_F |A^-1|_F of (N, 3, 3) matrices, inf where det A = 0 (closed form).

    ``adjugate``: :func:`_adjugate` of ``matrices`` if the caller has it (else computed)."""
    adjugate, det = _adjugate(matrices) if adjugate is None else adjugate
    adjugate_norm = np.sqrt(sum(entry * entry for entry in adjugate))
    norm = np.sqrt(np.einsum("nij,nij->n", matrices, matrices))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(det != 0.0, norm * adjugate_norm / np.abs(det), np.inf)


def _condition_numbers(matrices: np.ndarray, adjugate=None) -> np.ndarray:
    """Return the 2-norm condition numbers of (N, 3, 3) matrices, exact where it matters.

    The SVD of every matrix (``np.linalg.cond``) was half the cost of a Jacobian; the
    Frobenius condition number, in closed form, bounds it from above (cond_2 <= cond_F),
    so the SVD is needed only where cond_F comes near the singularity threshold (within
    a factor of 2: the closed form's own error is about cond x 1e-16 relative). Elsewhere
    cond_F stands in: the test ``cond > SINGULAR_CONDITION_NUMBER`` is false either way.
    """
    condition = _frobenius_condition(matrices, adjugate)
    suspect = ~(condition <= SINGULAR_CONDITION_NUMBER / 2.0)  # NaN or inf included
    if np.any(suspect):
        condition[suspect] = np.linalg.cond(matrices[suspect])
    return condition
