"""Cartesian metrics against hand cases, finite differences and brute-force distances."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import delta_ocp as dk
from delta_ocp.analysis.cartesian import cartesian_metrics, distance_to_polyline_mm
from delta_ocp.tasks.clearance import ClearancePlane
from delta_ocp.trajectory.piecewise import PiecewisePolynomial

KEY_POINTS = np.array(dk.PAPER_KEY_POINTS_MM, dtype=float)


def _resting_at(point_mm, duration_s=0.2):
    """A motion standing still at ``point_mm`` (one constant piece per segment)."""
    angles = dk.inverse_kinematics(np.asarray(point_mm, dtype=float))
    coefficients = np.zeros((4, 1, 3))
    coefficients[:, 0, :] = angles
    breaks = np.linspace(0.0, duration_s, 5)
    return PiecewisePolynomial(breaks, coefficients, key_point_breaks=(0, 1, 2, 3, 4))


def test_a_motion_at_rest_off_the_gate_has_the_hand_computed_metrics():
    # 30 mm straight below (in -z) the middle of the h4 -> h2 edge, which is not vertical:
    # its distance to the polyline is 30 mm times the cosine of the edge's slope.
    h4, h2 = KEY_POINTS[2], KEY_POINTS[3]
    middle = (h4 + h2) / 2.0
    point = middle - np.array([0.0, 0.0, 30.0])
    edge = (h2 - h4) / np.linalg.norm(h2 - h4)
    expected = 30.0 * np.sqrt(1.0 - edge[2] ** 2)
    plane = ClearancePlane((0.0, 0.0, 790.0), (0.0, 0.0, 1.0))
    metrics = cartesian_metrics(_resting_at(point), KEY_POINTS, dk.PAPER_GEOMETRY, plane)
    assert metrics.gate_deviation_mm == pytest.approx(expected, abs=1e-6)
    assert metrics.peak_height_mm == pytest.approx(point[2] - 750.0, abs=1e-6)
    assert metrics.path_length_mm == pytest.approx(0.0, abs=1e-6)
    assert metrics.peak_speed_mm_s == pytest.approx(0.0, abs=1e-9)
    assert metrics.clearance_margin_mm == pytest.approx(point[2] - 790.0, abs=1e-6)


def test_the_polyline_distance_matches_a_brute_force_sample_of_the_polyline():
    rng = np.random.default_rng(4)
    points = KEY_POINTS.mean(axis=0) + rng.normal(scale=200.0, size=(50, 3))
    steps = np.linspace(0, 1, 20001)[:, None]
    fine = np.concatenate([a + steps * (b - a) for a, b in itertools.pairwise(KEY_POINTS)])
    brute = np.min(np.linalg.norm(points[:, None] - fine[None], axis=-1), axis=1)
    # the brute-force polyline sample is at most ~0.03 mm coarse: it can only be farther
    exact = distance_to_polyline_mm(points, KEY_POINTS)
    assert np.all(exact <= brute + 1e-9)
    assert np.max(brute - exact) < 0.03


def test_speed_and_length_agree_with_finite_differences_of_the_forward_kinematics():
    problem = dk.paper_problem(time_bounds_s=(0.01, 0.1))
    spline = problem.spline([0.027225, 0.095557, 0.085610, 0.029190])
    metrics = cartesian_metrics(spline, problem.key_points_mm, problem.geometry)
    # independent: central differences of FK positions on a 4x finer grid
    t = np.linspace(0.0, spline.duration_s, 40001)
    points = dk.forward_kinematics(spline.position(t))
    speed = np.linalg.norm(np.gradient(points, t, axis=0), axis=1)
    assert metrics.peak_speed_mm_s == pytest.approx(speed.max(), rel=1e-4)
    length = np.trapezoid(speed, t)
    assert metrics.path_length_mm == pytest.approx(length, rel=1e-5)
    heights = points[:, 2] - 750.0  # the lift direction of the paper task is +z
    assert metrics.peak_height_mm == pytest.approx(heights.max(), abs=1e-3)


def test_the_clearance_margin_covers_only_the_span_between_its_key_points():
    problem = dk.paper_problem(time_bounds_s=(0.01, 0.1))
    spline = problem.spline([0.03, 0.09, 0.09, 0.03])
    plane = ClearancePlane((0.0, 0.0, 790.0), (0.0, 0.0, 1.0), first_key_point=1, last_key_point=3)
    margin = cartesian_metrics(spline, problem.key_points_mm, problem.geometry, plane)
    t = np.linspace(0.03, 0.21, 30001)  # h1 ... h2, independently sampled
    z = dk.forward_kinematics(spline.position(t))[:, 2]
    assert margin.clearance_margin_mm == pytest.approx(z.min() - 790.0, abs=1e-3)
    # over the whole motion the plane is crossed (pick and place lie below it)
    whole = ClearancePlane((0.0, 0.0, 790.0), (0.0, 0.0, 1.0), first_key_point=0, last_key_point=4)
    crossed = cartesian_metrics(spline, problem.key_points_mm, problem.geometry, whole)
    assert crossed.clearance_margin_mm == pytest.approx(-40.0, abs=1e-6)


def test_a_clearance_span_outside_the_path_is_refused():
    with pytest.raises(dk.DeltaOCPError, match="clearance key points"):
        ClearancePlane((0.0, 0.0, 790.0), (0.0, 0.0, 1.0), last_key_point=7).segments(4)
    with pytest.raises(dk.DeltaOCPError, match="normal"):
        ClearancePlane((0.0, 0.0, 790.0), (0.0, 0.0, 0.0))
