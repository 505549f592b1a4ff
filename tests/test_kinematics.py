"""Numeric Delta kinematics against the paper, an independent rod-length solver,
finite differences and geometric constructions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from delta_ocp import (
    PAPER_GEOMETRY,
    PAPER_KEY_POINTS_MM,
    DeltaOCPError,
    JointLimitError,
    SingularityError,
    UnreachablePointError,
    cartesian_velocity,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    joint_limit_violations,
)

G = PAPER_GEOMETRY
LOW, HIGH = G.joint_limits_rad

#: Table 2 of the paper (degrees), rows in path order h0, h1, h4, h2, h3.
TABLE_2_DEG = np.array(
    [
        [45.79, 17.36, -35.15],
        [49.48, 23.06, -26.6],
        [12.66, 2.99, -5.12],
        [-17.48, -4.79, 27.27],
        [-26.5, -12.75, 22.34],
    ]
)


def rod_length_residual_mm(theta_rad: float, point_mm, arm: int) -> float:
    """|elbow - wrist| - L2 for one arm, from the robot's construction (not the code's a, b, c)."""
    phi = G.arm_angles_rad[arm]
    radial = np.array([math.cos(phi), math.sin(phi), 0.0])
    shoulder = G.base_radius_mm * radial
    elbow = shoulder + G.upper_arm_mm * (
        math.cos(theta_rad) * radial + np.array([0.0, 0.0, math.sin(theta_rad)])
    )
    wrist = np.asarray(point_mm, dtype=float) + G.effector_radius_mm * radial
    return float(np.linalg.norm(elbow - wrist) - G.lower_arm_mm)


def random_joint_angles(seed: int, count: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(LOW, HIGH, size=(count, 3))


# --- the paper -----------------------------------------------------------------------


def test_table_2_reproduced_within_rounding():
    # The paper prints two decimals, so 0.02 deg covers its rounding (measured: < 0.01 deg).
    angles_deg = np.degrees(inverse_kinematics(np.array(PAPER_KEY_POINTS_MM)))
    np.testing.assert_allclose(angles_deg, TABLE_2_DEG, rtol=0.0, atol=0.02)


@pytest.mark.parametrize("point_index", range(5))
@pytest.mark.parametrize("arm", range(3))
def test_ik_equals_brentq_root_of_rod_length(point_index, arm):
    # Independent solution of |elbow - wrist| = L2 inside the joint range; the
    # paper's branch is the one root there.
    point = PAPER_KEY_POINTS_MM[point_index]
    f_low = rod_length_residual_mm(LOW, point, arm)
    f_high = rod_length_residual_mm(HIGH, point, arm)
    assert f_low * f_high < 0.0, "expected exactly one root inside the joint range"
    root = brentq(rod_length_residual_mm, LOW, HIGH, args=(point, arm), xtol=1e-14, rtol=1e-15)
    assert inverse_kinematics(point)[arm] == pytest.approx(root, abs=1e-10)
    assert math.degrees(root) == pytest.approx(TABLE_2_DEG[point_index, arm], abs=0.02)


def test_point_on_z_axis_gives_equal_angles_by_symmetry():
    point = (0.0, 0.0, 900.0)
    angles = inverse_kinematics(point)
    np.testing.assert_allclose(angles, angles[0], rtol=0.0, atol=1e-12)
    root = brentq(rod_length_residual_mm, LOW, HIGH, args=(point, 0), xtol=1e-14)
    assert angles[0] == pytest.approx(root, abs=1e-10)
    # Hand check of the number: in the arm plane the wrist is at (r, 900) and the
    # elbow at (R + L1 cos t, L1 sin t); (155 + 400 cos t)^2 + (400 sin t - 900)^2 = 1e6.
    t = angles[0]
    assert (155.0 + 400.0 * math.cos(t)) ** 2 + (400.0 * math.sin(t) - 900.0) ** 2 == (
        pytest.approx(1e6, rel=1e-12)
    )


# --- round trips and branches --------------------------------------------------------


def test_fk_then_ik_recovers_random_in_range_angles():
    angles = random_joint_angles(seed=1, count=10_000)
    points = forward_kinematics(angles)
    # FK's point must close every loop: independent rod-length check on a subset.
    for point, theta in zip(points[:200], angles[:200], strict=True):
        for arm in range(3):
            assert abs(rod_length_residual_mm(theta[arm], point, arm)) < 1e-8
    np.testing.assert_allclose(inverse_kinematics(points), angles, rtol=0.0, atol=1e-9)


def test_ik_then_fk_recovers_points_within_micrometre():
    points = forward_kinematics(random_joint_angles(seed=2, count=10_000))
    np.testing.assert_allclose(
        forward_kinematics(inverse_kinematics(points)), points, rtol=0.0, atol=1e-6
    )


def test_single_point_and_batch_shapes_agree():
    batch = inverse_kinematics(np.array(PAPER_KEY_POINTS_MM))
    assert batch.shape == (5, 3)
    assert inverse_kinematics(PAPER_KEY_POINTS_MM[0]).shape == (3,)
    np.testing.assert_array_equal(inverse_kinematics(PAPER_KEY_POINTS_MM[0]), batch[0])
    assert forward_kinematics(batch[0]).shape == (3,)


def test_other_branch_also_closes_the_loop():
    points = np.array(PAPER_KEY_POINTS_MM)
    elbow_out = inverse_kinematics(points)
    elbow_in = inverse_kinematics(points, branch=-1, check_limits=False)
    # A genuinely different root ...
    assert np.all(np.abs(elbow_in - elbow_out) > 0.1)
    # ... that also satisfies |elbow - wrist| = L2 (evaluated independently).
    for point, theta in zip(points, elbow_in, strict=True):
        for arm in range(3):
            assert abs(rod_length_residual_mm(theta[arm], point, arm)) < 1e-8
    # Those elbow-in angles are outside the paper's joint range.
    assert np.all(joint_limit_violations(elbow_in))
    with pytest.raises(JointLimitError):
        inverse_kinematics(points, branch=-1)


@settings(deadline=None, max_examples=50)
@given(
    st.lists(st.floats(min_value=LOW, max_value=HIGH), min_size=3, max_size=3),
    st.sampled_from([1, -1]),
)
def test_both_branches_satisfy_rod_length(theta, branch):
    point = forward_kinematics(np.array(theta))
    angles = inverse_kinematics(point, branch=branch, check_limits=False)
    for arm in range(3):
        assert abs(rod_length_residual_mm(angles[arm], point, arm)) < 1e-7


# --- Jacobian ------------------------------------------------------------------------


def test_jacobian_matches_central_differences_of_fk():
    angles = random_joint_angles(seed=3, count=200)
    step = 1e-6  # rad; truncation ~ step^2 * |p'''| ~ 1e-9 mm/rad, rounding ~ 1e-7 mm/rad
    fd = np.empty((len(angles), 3, 3))
    for k in range(3):
        delta = np.zeros(3)
        delta[k] = step
        fd[:, :, k] = (forward_kinematics(angles + delta) - forward_kinematics(angles - delta)) / (
            2.0 * step
        )
    analytic = jacobian(angles)
    scale = np.abs(fd).max(axis=(1, 2), keepdims=True)
    assert np.max(np.abs(analytic - fd) / scale) < 1e-6


def test_inverse_jacobian_matches_central_differences_of_ik():
    angles = random_joint_angles(seed=4, count=200)
    points = forward_kinematics(angles)
    step = 1e-3  # mm
    fd = np.empty((len(points), 3, 3))
    for k in range(3):
        delta = np.zeros(3)
        delta[k] = step
        fd[:, :, k] = (
            inverse_kinematics(points + delta, check_limits=False)
            - inverse_kinematics(points - delta, check_limits=False)
        ) / (2.0 * step)
    inverse = np.linalg.inv(jacobian(angles))
    scale = np.abs(fd).max(axis=(1, 2), keepdims=True)
    assert np.max(np.abs(inverse - fd) / scale) < 1e-6


def test_cartesian_velocity_matches_central_differences_of_fk_along_the_rates():
    # d/dh FK(q + h q') at h = 0 is the effector velocity for joint rates q'.
    angles = random_joint_angles(seed=5, count=200)
    rates = np.random.default_rng(6).normal(scale=5.0, size=angles.shape)  # rad/s
    step = 1e-7  # s
    fd = (forward_kinematics(angles + step * rates) - forward_kinematics(angles - step * rates)) / (
        2.0 * step
    )
    velocity = cartesian_velocity(angles, rates)
    scale = np.abs(fd).max(axis=1, keepdims=True)
    assert np.max(np.abs(velocity - fd) / scale) < 1e-6
    # The closed form agrees with the Jacobian's LAPACK solve to rounding.
    product = np.einsum("nij,nj->ni", jacobian(angles), rates)
    assert np.max(np.abs(velocity - product) / scale) < 1e-11


def singular_pose(theta1_deg: float, tilt_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """A serial singularity of arm 1, built from the geometry alone.

    The lower arm of arm 1 is placed in the plane spanned by its upper arm and its
    shoulder axis (tilted out of the arm plane by ``tilt_deg``), so its projection
    on the arm plane is aligned with the upper arm: the elbow's velocity is
    perpendicular to the rod and joint 1 cannot move the effector.
    """
    theta1 = math.radians(theta1_deg)
    tilt = math.radians(tilt_deg)
    along_upper_arm = np.array([math.cos(theta1), 0.0, math.sin(theta1)])
    shifted_elbow = np.array(
        [
            G.base_radius_mm - G.effector_radius_mm + G.upper_arm_mm * math.cos(theta1),
            0.0,
            G.upper_arm_mm * math.sin(theta1),
        ]
    )
    shoulder_axis = np.array([0.0, 1.0, 0.0])
    point = shifted_elbow + G.lower_arm_mm * (
        math.cos(tilt) * along_upper_arm + math.sin(tilt) * shoulder_axis
    )
    angles = inverse_kinematics(point, check_limits=False)
    # Arm 1's own root is a double root (located only to ~sqrt(eps)); use the exact one.
    angles[0] = theta1
    return point, angles


def test_screened_condition_numbers_decide_like_the_svd():
    # The Jacobian screens with the closed-form Frobenius condition number and takes the
    # SVD only near the threshold: the verdict must be numpy's 2-norm verdict, including
    # matrices right around SINGULAR_CONDITION_NUMBER and exactly singular ones.
    from delta_ocp.robot.kinematics import SINGULAR_CONDITION_NUMBER, _condition_numbers

    rng = np.random.default_rng(5)
    count = 20_000
    left, _ = np.linalg.qr(rng.normal(size=(count, 3, 3)))
    right, _ = np.linalg.qr(rng.normal(size=(count, 3, 3)))
    wanted = 10.0 ** rng.uniform(0.0, 10.0, count)  # cond_2 from 1 to 1e10, threshold 1e8
    middle = 10.0 ** rng.uniform(-1.0, 0.0, count)
    sigma = np.stack([np.ones(count), np.maximum(middle, 1.0 / wanted), 1.0 / wanted], axis=1)
    matrices = left @ (sigma[:, :, None] * right)
    matrices[:10, :, 2] = matrices[:10, :, 0]  # singular
    exact = np.linalg.cond(matrices)
    screened = _condition_numbers(matrices.copy())
    threshold = SINGULAR_CONDITION_NUMBER
    assert np.array_equal(screened > threshold, exact > threshold)
    assert np.sum(np.abs(np.log10(exact / threshold)) < 0.3) > 500  # many near the threshold
    # Far from the threshold the screen's value is an upper bound within sqrt(3)^2.
    far = exact < threshold / 100.0
    assert np.sum(far) > 10_000
    assert np.all(screened[far] >= exact[far] * (1 - 1e-9))
    assert np.all(screened[far] <= 3.0 * exact[far] * (1 + 1e-9))


@pytest.mark.parametrize(("theta1_deg", "tilt_deg"), [(50.0, 80.0), (70.0, 70.0), (80.0, 70.0)])
def test_serial_singularity_is_detected(theta1_deg, tilt_deg):
    point, angles = singular_pose(theta1_deg, tilt_deg)
    # The pose is a genuine assembly of the robot ...
    np.testing.assert_allclose(forward_kinematics(angles), point, atol=1e-8)
    # ... with arm 1's rod at the extreme of its reach (double root of the rod equation).
    assert abs(rod_length_residual_mm(angles[0], point, 0)) < 1e-8
    with pytest.raises(SingularityError, match=r"serial singularity of arm\(s\) \[1\]"):
        jacobian(angles)
    with pytest.raises(SingularityError, match=r"serial singularity of arm\(s\) \[1\]"):
        cartesian_velocity(angles, np.ones(3))
    # A regular pose nearby is accepted.
    moved = angles.copy()
    moved[0] += 1e-3
    assert np.all(np.isfinite(jacobian(moved)))


@pytest.mark.parametrize("stretch", [+1.0, -1.0], ids=["stretched", "folded"])
def test_all_three_arms_singular_on_the_z_axis(stretch):
    # All rods aligned with their upper arms (stretched: L1 + L2, folded: L1 - L2) and the
    # effector on the z axis: radial offset R - r + (L1 +- L2) cos t = 0 for every arm.
    reach = G.upper_arm_mm + stretch * G.lower_arm_mm
    cos_t = -(G.base_radius_mm - G.effector_radius_mm) / reach
    theta = math.acos(cos_t) * (1.0 if stretch > 0 else -1.0)
    angles = np.full(3, theta)
    point = forward_kinematics(angles)
    np.testing.assert_allclose(point[:2], 0.0, atol=1e-9)
    assert point[2] == pytest.approx(reach * math.sin(theta), rel=1e-12)
    # The Jacobian vanishes here, so no arm is "less singular" than the others.
    with pytest.raises(SingularityError, match=r"arm\(s\) \[1, 2, 3\]"):
        jacobian(angles)


# --- bad inputs ----------------------------------------------------------------------


def test_unreachable_point_names_point_and_arm():
    # Independently, only arm 1 can reach (800, 0, 1100): arms 2 and 3 never get the
    # rod length over a full turn of their joint.
    point = (800.0, 0.0, 1100.0)
    theta = np.linspace(-math.pi, math.pi, 20_001)
    reaches = []
    for arm in range(3):
        residual = np.array([rod_length_residual_mm(t, point, arm) for t in theta])
        reaches.append(residual.min() <= 0.0 <= residual.max())
    assert reaches == [True, False, False]
    points = np.array([PAPER_KEY_POINTS_MM[0], point])
    with pytest.raises(UnreachablePointError, match=r"\[800\.0, 0\.0, 1100\.0\].*arm 2"):
        inverse_kinematics(points)


def test_out_of_range_angle_names_joint_angle_and_range():
    angles = np.radians([85.0, 10.0, 10.0])
    point = forward_kinematics(angles)
    with pytest.raises(JointLimitError, match=r"joint 1 angle 85\.0000 deg.*\[-40, 80\] deg"):
        inverse_kinematics(point)
    np.testing.assert_allclose(inverse_kinematics(point, check_limits=False), angles, atol=1e-9)
    np.testing.assert_array_equal(joint_limit_violations(angles), [True, False, False])


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_point_is_rejected(bad):
    with pytest.raises(DeltaOCPError, match=r"points_mm\[1\] is not finite"):
        inverse_kinematics([[0.0, 0.0, 900.0], [0.0, bad, 900.0]])
    with pytest.raises(DeltaOCPError, match=r"angles_rad\[0\] is not finite"):
        forward_kinematics([0.1, bad, 0.2])


@pytest.mark.parametrize("shape", [(2,), (4,), (5, 2), (2, 3, 3)])
def test_wrong_point_shape_is_rejected(shape):
    with pytest.raises(DeltaOCPError, match="shape"):
        inverse_kinematics(np.zeros(shape))
    with pytest.raises(DeltaOCPError, match="shape"):
        forward_kinematics(np.zeros(shape))


def test_bad_branch_is_rejected():
    with pytest.raises(DeltaOCPError, match="branch must be"):
        inverse_kinematics(PAPER_KEY_POINTS_MM[0], branch=0)
