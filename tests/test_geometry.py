"""DeltaGeometry: the paper's values, frozen record, and validation messages."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from delta_ocp import PAPER_GEOMETRY, DeltaGeometry, DeltaOCPError


def test_paper_geometry_matches_section_2():
    # Section 2.1 / Table 1 of the paper: R, r, L1, L2 in mm, joint range -40..80 deg.
    assert PAPER_GEOMETRY.base_radius_mm == 205.0
    assert PAPER_GEOMETRY.effector_radius_mm == 50.0
    assert PAPER_GEOMETRY.upper_arm_mm == 400.0
    assert PAPER_GEOMETRY.lower_arm_mm == 1000.0
    assert PAPER_GEOMETRY.joint_limits_rad == pytest.approx(
        (math.radians(-40.0), math.radians(80.0)), abs=1e-15
    )
    assert PAPER_GEOMETRY.arm_angles_rad == pytest.approx(
        (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0), abs=1e-15
    )


def test_from_degrees_equals_radian_constructor():
    built = DeltaGeometry.from_degrees(205.0, 50.0, 400.0, 1000.0)
    assert built.arm_angles_rad == pytest.approx(PAPER_GEOMETRY.arm_angles_rad, abs=1e-15)
    assert built.joint_limits_rad == pytest.approx(PAPER_GEOMETRY.joint_limits_rad, abs=1e-15)


def test_geometry_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER_GEOMETRY.upper_arm_mm = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("field", ["base_radius_mm", "upper_arm_mm", "lower_arm_mm"])
@pytest.mark.parametrize("value", [-5.0, 0.0, math.nan, math.inf])
def test_non_positive_length_names_the_field(field, value):
    kwargs = dict(base_radius_mm=205.0, effector_radius_mm=50.0, upper_arm_mm=400.0)
    kwargs["lower_arm_mm"] = 1000.0
    kwargs[field] = value
    with pytest.raises(DeltaOCPError, match=field) as info:
        DeltaGeometry(**kwargs)
    assert repr(value) in str(info.value)


def test_negative_effector_radius_names_the_field():
    with pytest.raises(DeltaOCPError, match=r"effector_radius_mm.*-1\.0"):
        DeltaGeometry(205.0, -1.0, 400.0, 1000.0)


def test_geometry_that_cannot_close_is_rejected():
    # |R - r| = 1950 mm > L1 + L2 = 1400 mm: no wrist can ever meet an elbow.
    with pytest.raises(DeltaOCPError, match="cannot close"):
        DeltaGeometry(2000.0, 50.0, 400.0, 1000.0)


def test_bad_arm_angles_and_joint_limits():
    with pytest.raises(DeltaOCPError, match="arm_angles_rad"):
        DeltaGeometry(205.0, 50.0, 400.0, 1000.0, arm_angles_rad=(0.0, 1.0))
    with pytest.raises(DeltaOCPError, match="arm_angles_rad"):
        DeltaGeometry(205.0, 50.0, 400.0, 1000.0, arm_angles_rad=(0.0, 1.0, math.nan))
    with pytest.raises(DeltaOCPError, match="lower must be < upper"):
        DeltaGeometry(205.0, 50.0, 400.0, 1000.0, joint_limits_rad=(1.0, -1.0))
    with pytest.raises(DeltaOCPError, match="joint_limits_rad"):
        DeltaGeometry(205.0, 50.0, 400.0, 1000.0, joint_limits_rad=(0.0, math.inf))
    with pytest.raises(DeltaOCPError, match="joint_limits_rad"):
        DeltaGeometry(205.0, 50.0, 400.0, 1000.0, joint_limits_rad=(0.0,))


def test_numpy_scalars_are_accepted_and_non_numbers_rejected():
    built = DeltaGeometry(np.float32(205.0), np.float64(50.0), np.int64(400), 1000)
    assert built.upper_arm_mm == 400
    with pytest.raises(DeltaOCPError, match="upper_arm_mm"):
        DeltaGeometry(205.0, 50.0, True, 1000.0)
    with pytest.raises(DeltaOCPError, match="lower_arm_mm"):
        DeltaGeometry(205.0, 50.0, 400.0, "1000")
    with pytest.raises(DeltaOCPError, match="effector_radius_mm"):
        DeltaGeometry(205.0, "50", 400.0, 1000.0)
