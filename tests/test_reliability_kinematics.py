"""Reliability of the kinematics: huge points, degenerate geometries, the assembly mode
and round trips over the whole reachable workspace inside the joint range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from delta_ocp import (
    PAPER_GEOMETRY,
    DeltaGeometry,
    DeltaOCPError,
    SingularityError,
    UnreachablePointError,
    build_fk_function,
    forward_kinematics,
    inverse_kinematics,
)

G = PAPER_GEOMETRY
LOW, HIGH = G.joint_limits_rad


def rod_residuals_mm(point, angles) -> np.ndarray:
    """|elbow - wrist| - L2 per arm, built from the robot's construction alone."""
    out = []
    for phi, theta in zip(G.arm_angles_rad, angles, strict=True):
        radial = np.array([math.cos(phi), math.sin(phi), 0.0])
        elbow = G.base_radius_mm * radial + G.upper_arm_mm * (
            math.cos(theta) * radial + np.array([0.0, 0.0, math.sin(theta)])
        )
        wrist = np.asarray(point) + G.effector_radius_mm * radial
        out.append(np.linalg.norm(elbow - wrist) - G.lower_arm_mm)
    return np.array(out)


# --- item 1: huge coordinates --------------------------------------------------------


@pytest.mark.parametrize("point", [(1e160, 0, 800), (0, -1e153, 800), (0, 0, 1e300), (1e308,) * 3])
def test_huge_point_is_unreachable_not_nan(point):
    # Any reachable point has |p| <= R + L1 + L2 + r = 1655 mm (triangle inequality).
    with pytest.raises(UnreachablePointError, match=r"unreachable.*1655 mm"):
        inverse_kinematics(point)


def test_point_just_inside_and_outside_reach():
    # On the z axis the farthest reach is the stretched arm: (R - r)^2 + z^2 = (L1 + L2)^2.
    z_max = math.sqrt(1400.0**2 - 155.0**2)
    inverse_kinematics((0.0, 0.0, z_max - 1e-6), check_limits=False)
    with pytest.raises(UnreachablePointError):
        inverse_kinematics((0.0, 0.0, z_max + 1e-6), check_limits=False)


# --- item 2: degenerate geometries ---------------------------------------------------


@pytest.mark.parametrize(
    ("arm_angles_deg", "message"),
    [
        ((0.0, 0.0, 0.0), "distinct"),
        ((0.0, 360.0, 120.0), "distinct"),  # equal modulo 360
        ((0.0, 0.5, 180.0), "distinct"),
        ((0.0, 30.0, 60.0), "surround"),  # all on one side: one line crosses all three
        ((0.0, 90.0, 170.0), "surround"),  # a 190 deg gap
        ((0.0, 120.0, 1000.0), "360"),
    ],
)
def test_degenerate_arm_azimuths_are_rejected(arm_angles_deg, message):
    with pytest.raises(DeltaOCPError, match=message):
        DeltaGeometry.from_degrees(205.0, 50.0, 400.0, 1000.0, arm_angles_deg=arm_angles_deg)


@pytest.mark.parametrize("arm_angles_deg", [(0.0, 90.0, 180.0), (-120.0, 0.0, 120.0), (10, 5, 0)])
def test_arms_surrounding_the_axis_are_accepted(arm_angles_deg):
    # (10, 5, 0) has a 350 deg gap: rejected; the others have every gap <= 180 deg.
    if arm_angles_deg == (10, 5, 0):
        with pytest.raises(DeltaOCPError, match="surround"):
            DeltaGeometry.from_degrees(205.0, 50.0, 400.0, 1000.0, arm_angles_deg=arm_angles_deg)
        return
    geometry = DeltaGeometry.from_degrees(205.0, 50.0, 400.0, 1000.0, arm_angles_deg=arm_angles_deg)
    angles = np.random.default_rng(5).uniform(LOW, HIGH, size=(2000, 3))
    points = forward_kinematics(angles, geometry)
    assert np.all(np.isfinite(points))
    np.testing.assert_allclose(inverse_kinematics(points, geometry), angles, atol=1e-9)


def test_elbow_reaching_the_axis_is_rejected():
    # R = r and a joint range up to 100 deg: at 90 deg every shifted elbow is on the z
    # axis, so the three sphere centres are collinear.
    with pytest.raises(DeltaOCPError, match="central axis"):
        DeltaGeometry.from_degrees(50.0, 50.0, 400.0, 1000.0, joint_limits_deg=(-40.0, 100.0))


@pytest.mark.parametrize("limits_deg", [(-200.0, 80.0), (-40.0, 181.0)])
def test_joint_range_beyond_half_turn_is_rejected(limits_deg):
    with pytest.raises(DeltaOCPError, match="180"):
        DeltaGeometry.from_degrees(205.0, 50.0, 400.0, 1000.0, joint_limits_deg=limits_deg)


@pytest.mark.parametrize("field", ["base_radius_mm", "effector_radius_mm", "upper_arm_mm"])
@pytest.mark.parametrize("value", [1e308, 1e6, 1e-9])
def test_lengths_outside_validated_range_are_rejected(field, value):
    kwargs = dict(base_radius_mm=205.0, effector_radius_mm=50.0, upper_arm_mm=400.0)
    kwargs[field] = value
    if field == "effector_radius_mm" and value == 1e-9:
        DeltaGeometry(lower_arm_mm=1000.0, **kwargs)  # r may be (nearly) 0
        return
    with pytest.raises(DeltaOCPError, match=field):
        DeltaGeometry(lower_arm_mm=1000.0, **kwargs)


def test_fk_raises_instead_of_nan_on_collinear_elbows():
    # Outside the joint range: 155 + 400 cos(t) = 0 puts every shifted elbow on the axis.
    theta = math.acos(-155.0 / 400.0)
    angles = np.array([theta, theta, theta])
    with pytest.raises(SingularityError, match="one line"):
        forward_kinematics(angles)


def test_fk_never_returns_nan_over_a_full_turn():
    angles = np.random.default_rng(6).uniform(-math.pi, math.pi, size=(5_000, 3))
    ok = 0
    for row in angles:
        try:
            point = forward_kinematics(row)
        except (UnreachablePointError, SingularityError):
            continue
        assert np.all(np.isfinite(point))
        ok += 1
    assert ok > 250


# --- item 3: assembly mode and round trips -------------------------------------------


def test_mirror_assembly_point_is_found_and_rejected():
    # Near the z axis with all arms near 78 deg the rods point back through the base: the
    # mirror image (in the elbows' plane) of the usual pose has the same joint angles.
    angles = np.radians([78.72319566, 76.46813369, 75.18836401])
    usual = forward_kinematics(angles)
    mirror = forward_kinematics(angles, assembly=-1)
    assert usual[2] > 0.0 > mirror[2]
    for point in (usual, mirror):  # both close every loop (independent residual)
        assert np.max(np.abs(rod_residuals_mm(point, angles))) < 1e-8
    np.testing.assert_allclose(inverse_kinematics(usual), angles, atol=1e-9)
    np.testing.assert_allclose(inverse_kinematics(mirror, assembly=-1), angles, atol=1e-9)
    with pytest.raises(UnreachablePointError, match="assembly mode"):
        inverse_kinematics(mirror)


@pytest.mark.parametrize("assembly", [+1, -1])
def test_dense_joint_sampling_fk_ik_fk_round_trip(assembly):
    angles = np.random.default_rng(7).uniform(LOW, HIGH, size=(100_000, 3))
    points = forward_kinematics(angles, assembly=assembly)
    back = inverse_kinematics(points, check_limits=False, assembly=assembly)
    inside = np.all((back >= LOW) & (back <= HIGH), axis=1)
    assert inside.sum() > (99_000 if assembly > 0 else 20)
    again = forward_kinematics(back[inside], assembly=assembly)
    np.testing.assert_allclose(again, points[inside], rtol=0.0, atol=1e-9)
    if assembly > 0:  # the paper's mode: IK recovers the angles themselves
        np.testing.assert_allclose(back, angles, rtol=0.0, atol=1e-9)


def reachable_by_every_arm(points, margin_mm=1e-6) -> np.ndarray:
    """Independent reachability: each wrist's distance range to its elbow circle spans L2."""
    ok = np.ones(len(points), dtype=bool)
    for phi in G.arm_angles_rad:
        radial = np.array([math.cos(phi), math.sin(phi), 0.0])
        tangent = np.array([-math.sin(phi), math.cos(phi), 0.0])
        q = points + G.effector_radius_mm * radial - G.base_radius_mm * radial
        in_plane = np.hypot(q @ radial, q[:, 2])
        across = q @ tangent
        nearest = np.hypot(in_plane - G.upper_arm_mm, across)
        farthest = np.hypot(in_plane + G.upper_arm_mm, across)
        ok &= (nearest < G.lower_arm_mm - margin_mm) & (G.lower_arm_mm + margin_mm < farthest)
    return ok


def test_random_points_ik_fk_round_trip_includes_points_above_the_elbows():
    rng = np.random.default_rng(8)
    # A box over the workspace plus a thin column on the axis behind the base, where the
    # mirror-assembly points live (the larger-z root was wrong there by up to ~2 m).
    box = rng.uniform([-1400, -1400, -1400], [1400, 1400, 1500], size=(400_000, 3))
    column = rng.uniform([-3, -3, -700], [3, 3, -450], size=(100_000, 3))
    points = np.concatenate([box, column])
    points = points[reachable_by_every_arm(points)]
    angles = inverse_kinematics(points, check_limits=False, assembly=None)
    inside = np.all((angles >= LOW) & (angles <= HIGH), axis=1)
    points, angles = points[inside], angles[inside]
    error = {
        m: np.linalg.norm(forward_kinematics(angles, assembly=m) - points, axis=1) for m in (1, -1)
    }
    # Every in-range point is recovered by FK in one of the two modes ...
    assert np.max(np.minimum(error[1], error[-1])) < 1e-9
    usual, mirror = error[1] < 1e-9, error[-1] < 1e-9
    assert usual.sum() > 1000 and (mirror & ~usual).sum() > 10
    # ... and IK accepts each point exactly in the mode that recovers it.
    inverse_kinematics(points[usual])
    inverse_kinematics(points[mirror], assembly=-1)
    for point in points[mirror & ~usual][:20]:
        with pytest.raises(UnreachablePointError, match="assembly mode"):
            inverse_kinematics(point)


@pytest.mark.parametrize("assembly", [+1, -1])
def test_symbolic_fk_matches_numeric_in_both_modes(assembly):
    angles = np.random.default_rng(9).uniform(LOW, HIGH, size=(300, 3))
    fk = build_fk_function(assembly=assembly)
    symbolic = np.array([np.asarray(fk(a)).ravel() for a in angles])
    np.testing.assert_allclose(
        symbolic, forward_kinematics(angles, assembly=assembly), rtol=0, atol=1e-9
    )
