"""The extended NLP: free coefficients and a free via point, against independent references."""

from __future__ import annotations

import numpy as np
import pytest
from test_family import _conditions_residual

import delta_ocp as dk
from delta_ocp.analysis.cartesian import cartesian_metrics
from delta_ocp.tasks.clearance import ClearancePlane

#: Only the embedded 4-3-3-4 start: the cheapest run that still exercises every part.
QUICK = {"n_random_starts": 0, "include_upper_start": False}


@pytest.fixture(scope="module")
def paper_v10():
    return dk.SegmentTimeProblem(
        np.array(dk.PAPER_KEY_POINTS_MM), dk.KinematicLimits(10.0), time_bounds_s=(0.01, 0.1)
    )


@pytest.fixture(scope="module")
def spline_optimum(paper_v10):
    result = dk.solve(paper_v10, "ipopt")
    assert result.success
    return result


def test_free_coefficients_beat_the_4334_optimum_and_meet_every_condition(
    paper_v10, spline_optimum
):
    # 4-4-4-4 contains 4-3-3-4 (a cubic is a quartic with a zero leading coefficient)
    result = dk.solve(paper_v10, "ipopt_free", options={"degrees": [4, 4, 4, 4], **QUICK})
    assert result.success and result.certificate.feasible
    assert result.fun < spline_optimum.fun - 1e-3  # 0.2059 s against 0.2376 s
    coefficients = result.trajectory.coefficients
    residual = _conditions_residual(
        coefficients, result.trajectory.durations_s, paper_v10.knots_rad
    )
    assert residual < 1e-9
    # the velocity limit, sampled independently of the certificate's roots
    t = np.linspace(0.0, result.trajectory.duration_s, 20001)
    assert np.max(np.abs(result.trajectory.velocity(t))) <= 10.0 * (1 + 1e-9)


def test_a_free_via_point_is_never_slower_and_its_symbolic_ik_matches_the_numeric(
    paper_v10, spline_optimum
):
    box = [[-150.0, -150.0, -60.0], [150.0, 150.0, 60.0]]
    result = dk.solve(paper_v10, "ipopt_free", options={"via_box_mm": box, **QUICK})
    assert result.success
    assert result.fun <= spline_optimum.fun + 1e-12
    moved = result.info["key_points_mm"]
    offset = moved[2] - paper_v10.key_points_mm[2]
    assert np.all(offset >= np.array(box[0]) - 1e-9) and np.all(offset <= np.array(box[1]) + 1e-9)
    assert np.allclose(np.delete(moved, 2, axis=0), np.delete(paper_v10.key_points_mm, 2, axis=0))
    ik = dk.build_ik_function(paper_v10.geometry)
    fk = dk.build_fk_function(paper_v10.geometry)
    numeric = dk.inverse_kinematics(moved[2], paper_v10.geometry)
    assert np.max(np.abs(np.asarray(ik(moved[2])).ravel() - numeric)) < 1e-9
    knot = result.trajectory.key_point_positions()[2]
    assert np.max(np.abs(knot - numeric)) < 1e-9  # the motion passes the numeric IK's knot
    assert np.max(np.abs(np.asarray(fk(knot)).ravel() - dk.forward_kinematics(knot))) < 1e-9


@pytest.mark.slow
def test_lowered_lift_points_stop_at_the_clearance_plane():
    plane = ClearancePlane((0.0, 0.0, 790.0), (0.0, 0.0, 1.0))
    problem = dk.SegmentTimeProblem(
        np.array(dk.PAPER_KEY_POINTS_MM),
        dk.KinematicLimits(10.0, 400.0),
        time_bounds_s=(0.01, 0.1),
        clearance=plane,
    )
    options = {"via_box_mm": [[-150, -150, -60], [150, 150, 60]], "lift_range_mm": [-30, 40]}
    result = dk.solve(problem, "ipopt_free", options={**options, **QUICK})
    assert result.success
    # the NLP would lower the lift points further; the plane 10 mm below them stops it
    metrics = cartesian_metrics(
        result.trajectory, result.info["key_points_mm"], problem.geometry, plane
    )
    assert metrics.clearance_margin_mm == pytest.approx(0.0, abs=1e-3)
    assert result.info["lift_offsets_mm"][0] == pytest.approx(-10.0, abs=1e-3)
