"""The one certificate: exact joint range, key points, rest and bounds, against dense sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

import delta_ocp as dk
from delta_ocp.check.certificate import FEASIBILITY_TOLERANCE, certify
from delta_ocp.check.joint_range import bernstein_matrix, joint_range_violation
from delta_ocp.trajectory.piecewise import PiecewisePolynomial


def _overshooting_problem():
    """Knots inside -40..80 deg whose 4-3-3-4 overshoots the upper limit between knots.

    A short, steep rise to a knot near the top of the range followed by a long
    segment makes the C2 spline carry its velocity past the knot. Searched with a
    fixed seed over knot sets at the paper geometry (knots from FK of joint angles).
    """
    geometry = dk.PAPER_GEOMETRY
    rng = np.random.default_rng(7)
    low, high = geometry.joint_limits_rad
    for _ in range(2000):
        angles = rng.uniform(low + 0.05, high - 0.05, size=(5, 3))
        angles[2, 0] = high - 0.01  # a knot just below the upper limit
        try:
            points = dk.forward_kinematics(angles, geometry)
            problem = dk.SegmentTimeProblem(
                points, dk.KinematicLimits(100.0), time_bounds_s=(0.01, 1.0), geometry=geometry
            )
        except dk.DeltaOCPError:
            continue
        times = np.array([0.3, 0.05, 0.6, 0.3])
        spline = problem.spline(times)
        dense = spline.sample(200001)["position_rad"]
        if dense.max() > high + 1e-3:
            return problem, times, spline, dense
    raise AssertionError("no overshooting case found")


def test_spline_through_knots_in_range_that_overshoots_is_infeasible():
    problem, times, spline, dense = _overshooting_problem()
    low, high = problem.geometry.joint_limits_rad
    assert np.all((problem.knots_rad >= low) & (problem.knots_rad <= high))
    certificate = certify(problem, spline, times)
    assert not certificate.feasible
    # The exact extreme matches a 200,001-point sample to the sample's resolution.
    assert np.max(certificate.max_angle_rad) >= dense.max() - 1e-12
    assert np.max(certificate.max_angle_rad) == pytest.approx(dense.max(), abs=1e-7)
    width = high - low
    expected = (dense.max() - high) / width
    assert certificate.joint_range_violation == pytest.approx(expected, abs=1e-7)
    assert certificate.max_violation >= certificate.joint_range_violation
    # The batch evaluation the swarms use sees the same violation.
    batch = problem.evaluate(times[None]).check
    assert batch.joint_range_violation[0] == pytest.approx(certificate.joint_range_violation)
    assert not batch.feasible[0]


def test_bernstein_hull_contains_the_polynomial():
    rng = np.random.default_rng(3)
    coeffs = rng.normal(size=(200, 6))
    hull = coeffs @ bernstein_matrix(5).T
    s = np.linspace(0.0, 1.0, 2001)
    values = np.polynomial.polynomial.polyval(s, coeffs.T)  # (200, 2001)
    assert np.all(values.min(axis=1) >= hull.min(axis=1) - 1e-12)
    assert np.all(values.max(axis=1) <= hull.max(axis=1) + 1e-12)
    # End values are the end Bernstein coefficients exactly.
    assert np.allclose(hull[:, 0], coeffs[:, 0]) and np.allclose(hull[:, -1], coeffs.sum(axis=1))


def test_joint_range_violation_is_exact_near_the_limits():
    rng = np.random.default_rng(11)
    limits = (-0.5, 0.5)
    coefficients = rng.normal(scale=0.15, size=(200, 3, 5, 2))  # (B, P, D + 1, J)
    violation = joint_range_violation(coefficients, limits)
    s = np.linspace(0.0, 1.0, 20001)
    values = np.einsum("bpmj,ms->bpjs", coefficients, s[None, :] ** np.arange(5)[:, None])
    dense = np.maximum(-0.5 - values.min(axis=(1, 2, 3)), values.max(axis=(1, 2, 3)) - 0.5)
    outside = dense > 0.0
    assert 20 < outside.sum() < 180  # both kinds are exercised
    assert np.allclose(violation[outside], dense[outside], atol=1e-8)
    assert np.all(violation[~outside] <= 0.0)  # inside: a negative bound, same verdict
    assert np.all(violation >= dense - 1e-9)  # never below the truth


def test_certificate_agrees_with_the_batch_checker_on_the_paper_row():
    problem = dk.paper_problem()
    times = np.array([0.05, 0.0873, 0.0758, 0.05])
    certificate = problem.certify(problem.spline(times), times)
    check = problem.evaluate(times[None]).check
    assert certificate.velocity_ratio == pytest.approx(check.velocity_ratio[0], rel=1e-15)
    assert certificate.max_violation == pytest.approx(check.max_violation[0], rel=1e-12)
    # The paper's Table 3 row is 0.0969 % over 10 rad/s (README, hand-checked).
    assert certificate.max_violation == pytest.approx(9.686e-4, abs=1e-7)
    assert not certificate.feasible
    assert certificate.key_point_violation < 1e-15 and certificate.rest_violation < 1e-12


def test_wrong_key_points_and_motion_not_at_rest_fail():
    problem = dk.paper_problem()
    times = np.full(4, 0.1)
    spline = problem.spline(times)
    offset = spline.coefficients.copy()
    offset[:, 0, :] += 1e-6  # every piece 1 µrad off: misses every key point by 1 µrad
    shifted = PiecewisePolynomial(spline.breakpoints_s, offset, spline.key_point_breaks)
    certificate = certify(problem, shifted)
    width = np.ptp(problem.geometry.joint_limits_rad)
    assert certificate.key_point_violation == pytest.approx(1e-6 / width, rel=1e-6)
    assert not certificate.feasible
    # A motion starting with 1 rad/s at the first key point is not at rest.
    moving = spline.coefficients.copy()
    moving[0, 1, :] += 1.0 * times[0]  # q'(0) = c1 / t1
    moving[0, 2, :] -= 1.0 * times[0]  # keep q(1) of the piece: c1 + c2 unchanged
    certificate = certify(
        problem, PiecewisePolynomial(spline.breakpoints_s, moving, spline.key_point_breaks)
    )
    assert certificate.rest_violation == pytest.approx(1.0 / 10.0, rel=1e-9)
    assert not certificate.feasible


def test_time_bounds_are_part_of_the_verdict():
    problem = dk.paper_problem(time_bounds_s=(0.05, 0.1))
    times = np.array([0.12, 0.12, 0.12, 0.12])  # slow enough, but outside the box
    certificate = problem.certify(problem.spline(times), times)
    assert certificate.max_violation < 0.0
    assert certificate.time_bounds_violation == pytest.approx(0.02 / 0.1)
    assert not certificate.feasible
    assert problem.certify(problem.spline(times)).feasible  # as a bare motion it is fine


def test_retiming_divides_derivative_r_by_scale_to_the_r():
    problem = dk.paper_problem()
    spline = problem.spline([0.05, 0.0873, 0.0758, 0.05])
    before = certify(problem, spline)
    after = certify(problem, spline.retimed(1.25))
    assert after.peak_velocity_rad_s == pytest.approx(before.peak_velocity_rad_s / 1.25, rel=1e-13)
    assert after.peak_acceleration_rad_s2 == pytest.approx(
        before.peak_acceleration_rad_s2 / 1.25**2, rel=1e-13
    )
    assert after.peak_jerk_rad_s3 == pytest.approx(before.peak_jerk_rad_s3 / 1.25**3, rel=1e-13)
    assert np.allclose(after.max_angle_rad, before.max_angle_rad)


def test_from_local_reproduces_the_spline():
    problem = dk.paper_problem()
    spline = problem.spline([0.05, 0.0873, 0.0758, 0.05])
    rebuilt = PiecewisePolynomial.from_local(
        spline.breakpoints_s, spline.local_coefficients(), spline.key_point_breaks
    )
    t = np.linspace(0.0, spline.duration_s, 777)
    for order in range(4):
        assert np.allclose(
            rebuilt.evaluate(t, order), spline.evaluate(t, order), rtol=1e-12, atol=1e-9
        )


def test_one_tolerance_constant():
    assert FEASIBILITY_TOLERANCE == dk.FEASIBILITY_TOLERANCE and 0.0 < FEASIBILITY_TOLERANCE < 1e-6
    assert math.isfinite(FEASIBILITY_TOLERANCE)
