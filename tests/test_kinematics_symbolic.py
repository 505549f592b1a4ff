"""CasADi kinematics against the numeric implementation (and the paper's Table 2)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from delta_ocp import (
    PAPER_GEOMETRY,
    PAPER_KEY_POINTS_MM,
    DeltaGeometry,
    DeltaOCPError,
    build_fk_function,
    build_ik_function,
    forward_kinematics,
    inverse_kinematics,
)

N_POINTS = 10_000


@pytest.fixture(scope="module")
def reachable():
    """Seeded random in-range joint angles and their FK points, (N, 3) each."""
    low, high = PAPER_GEOMETRY.joint_limits_rad
    angles = np.random.default_rng(11).uniform(low, high, size=(N_POINTS, 3))
    return angles, forward_kinematics(angles)


def test_functions_are_named_with_named_ports():
    ik, fk = build_ik_function(), build_fk_function()
    assert ik.name() == "inverse_kinematics"
    assert (ik.name_in(), ik.name_out()) == (["point_mm"], ["angles_rad"])
    assert fk.name() == "forward_kinematics"
    assert (fk.name_in(), fk.name_out()) == (["angles_rad"], ["point_mm"])


@pytest.mark.parametrize("branch", [1, -1])
def test_symbolic_ik_equals_numeric_on_random_reachable_points(reachable, branch):
    angles, points = reachable
    numeric = inverse_kinematics(points, branch=branch, check_limits=False)
    symbolic = np.array(build_ik_function(branch=branch).map(N_POINTS)(points.T)).T
    np.testing.assert_allclose(symbolic, numeric, rtol=0.0, atol=1e-9)
    if branch == 1:
        np.testing.assert_allclose(symbolic, angles, rtol=0.0, atol=1e-9)


def test_symbolic_fk_equals_numeric(reachable):
    angles, points = reachable
    symbolic = np.array(build_fk_function().map(N_POINTS)(angles.T)).T
    np.testing.assert_allclose(symbolic, points, rtol=0.0, atol=1e-8)


def test_symbolic_ik_reproduces_table_2():
    table_deg = np.array(
        [
            [45.79, 17.36, -35.15],
            [49.48, 23.06, -26.6],
            [12.66, 2.99, -5.12],
            [-17.48, -4.79, 27.27],
            [-26.5, -12.75, 22.34],
        ]
    )
    points = np.array(PAPER_KEY_POINTS_MM)
    angles = np.array(build_ik_function().map(5)(points.T)).T
    np.testing.assert_allclose(np.degrees(angles), table_deg, rtol=0.0, atol=0.02)


def test_symbolic_jacobians_are_mutual_inverses(reachable):
    # AD through both closed forms: d(IK)/dp at FK(theta) times d(FK)/dtheta = I.
    angles, points = reachable
    theta = ca.SX.sym("theta", 3)
    point = ca.SX.sym("p", 3)
    j_fk = ca.Function("j_fk", [theta], [ca.jacobian(build_fk_function()(theta), theta)])
    j_ik = ca.Function("j_ik", [point], [ca.jacobian(build_ik_function()(point), point)])
    for theta_k, point_k in zip(angles[:50], points[:50], strict=True):
        product = np.array(j_ik(point_k)) @ np.array(j_fk(theta_k))
        np.testing.assert_allclose(product, np.eye(3), rtol=0.0, atol=1e-9)


def test_other_geometry_is_honoured():
    geometry = DeltaGeometry(150.0, 40.0, 300.0, 800.0)
    low, high = geometry.joint_limits_rad
    angles = np.random.default_rng(12).uniform(low, high, size=(500, 3))
    points = forward_kinematics(angles, geometry)
    symbolic = np.array(build_ik_function(geometry).map(500)(points.T)).T
    np.testing.assert_allclose(symbolic, angles, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(
        np.array(build_fk_function(geometry).map(500)(angles.T)).T, points, atol=1e-8
    )


def test_unreachable_point_gives_nan_symbolically():
    # Documented behaviour: reachability is checked by the numeric IK, not here.
    assert np.all(np.isnan(np.array(build_ik_function()([0.0, 0.0, 1500.0]))))


def test_bad_branch_is_rejected():
    with pytest.raises(DeltaOCPError, match="branch must be"):
        build_ik_function(branch=2)
