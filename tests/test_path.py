"""Gate paths against the paper's key points (Section 3.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from delta_ocp import PAPER_KEY_POINTS_MM, DeltaOCPError, GatePath, gate_path

# Section 3.2, typed from the paper's text.
H0, H1, H4, H2, H3 = (
    (-400.0, -300.0, 750.0),
    (-400.0, -300.0, 800.0),
    (-100.0, -50.0, 850.0),
    (200.0, 200.0, 800.0),
    (200.0, 200.0, 750.0),
)


def test_paper_key_points_in_path_order():
    np.testing.assert_array_equal(np.array(PAPER_KEY_POINTS_MM), [H0, H1, H4, H2, H3])


def test_gate_path_gives_the_papers_five_points():
    path = gate_path(H0, H3, 50.0)
    np.testing.assert_array_equal(path.points_mm, [H0, H1, H4, H2, H3])
    assert path.n_segments == 4


def test_without_mid_point_gives_the_4_3_4_path():
    path = gate_path(H0, H3, 50.0, with_mid_point=False)
    np.testing.assert_array_equal(path.points_mm, [H0, H1, H2, H3])
    assert path.n_segments == 3


def test_explicit_mid_point_is_honoured():
    mid = (10.0, 20.0, 900.0)
    path = gate_path(H0, H3, 50.0, mid_mm=mid)
    np.testing.assert_array_equal(path.points_mm, [H0, H1, mid, H2, H3])


def test_mid_lift_moves_only_the_mid_point():
    path = gate_path(H0, H3, 50.0, mid_lift_mm=100.0)
    np.testing.assert_array_equal(path.points_mm[[0, 1, 3, 4]], [H0, H1, H2, H3])
    np.testing.assert_array_equal(path.points_mm[2], [-100.0, -50.0, 900.0])


def test_points_are_read_only():
    path = gate_path(H0, H3, 50.0)
    with pytest.raises(ValueError, match="read-only"):
        path.points_mm[0, 0] = 1.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(pick_mm=(0.0, 0.0), place_mm=H3, lift_mm=50.0), "pick_mm"),
        (dict(pick_mm=H0, place_mm=(0.0, math.nan, 1.0), lift_mm=50.0), "place_mm"),
        (dict(pick_mm=H0, place_mm=H3, lift_mm=0.0), "lift_mm"),
        (dict(pick_mm=H0, place_mm=H3, lift_mm=math.inf), "lift_mm"),
    ],
)
def test_bad_gate_path_inputs(kwargs, message):
    with pytest.raises(DeltaOCPError, match=message):
        gate_path(**kwargs)


def test_bad_gate_path_records():
    with pytest.raises(DeltaOCPError, match="shape"):
        GatePath(np.zeros((1, 3)))
    with pytest.raises(DeltaOCPError, match="shape"):
        GatePath(np.zeros((4, 2)))
    with pytest.raises(DeltaOCPError, match=r"points_mm\[1\] is not finite"):
        GatePath(np.array([H0, (0.0, math.inf, 0.0)]))
    with pytest.raises(DeltaOCPError, match=r"points_mm\[1\] and points_mm\[2\] coincide"):
        GatePath(np.array([H0, H1, H1]))
    with pytest.raises(DeltaOCPError, match="coincide"):
        gate_path(H0, H3, 50.0, mid_mm=H1)
