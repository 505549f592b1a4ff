"""The one-point IK in plain floats (what `delta-ocp ik` runs) against the NumPy IK.

Both implementations must give the same angles and, for every bad point, the same
error class and message: on thousands of seeded random points over several robots,
drawn so that every outcome occurs (reachable, unreachable by an arm, beyond reach,
in the mirror assembly only, outside the joint range), in both branches and modes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from delta_ocp import PAPER_GEOMETRY, DeltaGeometry, DeltaOCPError, inverse_kinematics
from delta_ocp.robot.kinematics import forward_kinematics
from delta_ocp.robot.point_kinematics import point_inverse_kinematics

_PAPER_LENGTHS = (PAPER_GEOMETRY.base_radius_mm, PAPER_GEOMETRY.effector_radius_mm,
                  PAPER_GEOMETRY.upper_arm_mm, PAPER_GEOMETRY.lower_arm_mm)  # fmt: skip
GEOMETRIES = {
    "paper": PAPER_GEOMETRY,
    "small": DeltaGeometry.from_degrees(100.0, 30.0, 180.0, 420.0),
    "wide range": DeltaGeometry.from_degrees(*_PAPER_LENGTHS, joint_limits_deg=(-80.0, 110.0)),
    "odd arms": DeltaGeometry.from_degrees(*_PAPER_LENGTHS, arm_angles_deg=(10.0, 140.0, 250.0)),
}


def _outcome(solve, point, geometry, **options):
    """("ok", angles) or (error class name, message)."""
    try:
        return "ok", np.asarray(solve(point, geometry, **options), dtype=float)
    except DeltaOCPError as exc:
        return type(exc).__name__, str(exc)


def _random_points(rng, geometry, count: int) -> np.ndarray:
    """Points from FK of random joint angles (inside and beyond the range, both modes)
    and points drawn in a box reaching past the robot (unreachable ones)."""
    low, high = geometry.joint_limits_rad
    width = high - low
    angles = rng.uniform(low - 0.3 * width, high + 0.3 * width, size=(count, 3))
    points = []
    for assembly in (1, -1):
        try:
            fk = forward_kinematics(angles, geometry, assembly=assembly)
        except DeltaOCPError:  # a singular draw: keep the rest, row by row
            fk = []
            for row in angles:
                try:
                    fk.append(forward_kinematics(row, geometry, assembly=assembly))
                except DeltaOCPError:
                    pass
            fk = np.array(fk).reshape(-1, 3)
        points.append(fk)
    size = geometry.upper_arm_mm + geometry.lower_arm_mm + geometry.base_radius_mm
    points.append(rng.uniform(-1.1 * size, 1.1 * size, size=(count, 3)))
    return np.concatenate(points)


@pytest.mark.parametrize("name", GEOMETRIES)
def test_point_ik_gives_the_numpy_iks_angles_and_errors(name):
    geometry = GEOMETRIES[name]
    rng = np.random.default_rng([2026, len(name)])
    seen = set()
    for point in _random_points(rng, geometry, 400):
        for options in ({}, {"branch": -1}, {"assembly": -1}, {"assembly": None},
                        {"check_limits": False}):  # fmt: skip
            numeric = _outcome(inverse_kinematics, point, geometry, **options)
            plain = _outcome(point_inverse_kinematics, tuple(point), geometry, **options)
            assert plain[0] == numeric[0], (point.tolist(), options, plain, numeric)
            if numeric[0] == "ok":
                np.testing.assert_allclose(plain[1], numeric[1], rtol=0, atol=1e-12)
            else:
                assert plain[1] == numeric[1]
            seen.add(numeric[0] if numeric[0] != "UnreachablePointError" else numeric[1][-40:])
    # Every outcome occurred: angles, each kind of unreachable point, the joint range.
    assert "ok" in seen and "JointLimitError" in seen
    assert any("lower arm" in s for s in seen)  # unreachable by an arm
    assert any("only the mirror assembly reaches it)" in s for s in seen)
    assert any("from the base centre" in s for s in seen)  # beyond R + L1 + L2 + r


def test_point_ik_matches_the_paper_table_point():
    # (0, 0, 750) mm: the three arms alike by symmetry, -12.7617 deg each (the CLI's line).
    angles = point_inverse_kinematics((0.0, 0.0, 750.0))
    assert [round(math.degrees(a), 4) for a in angles] == [-12.7617] * 3
    assert angles == pytest.approx(tuple(inverse_kinematics([0.0, 0.0, 750.0])), abs=1e-15)


@pytest.mark.parametrize(
    ("point", "message"),
    [
        ((0.0, 0.0), "must have shape (3,) or (N, 3), got (2,)"),
        ((0.0, math.nan, 750.0), "points_mm[0] is not finite: [0.0, nan, 750.0]"),
        ((0.0, 0.0, math.inf), "points_mm[0] is not finite"),
        (("a", 0.0, 750.0), "points_mm must be 3 numbers"),
    ],
)
def test_bad_points_are_named(point, message):
    with pytest.raises(DeltaOCPError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("]", r"\]")):  # fmt: skip
        point_inverse_kinematics(point)


def test_bad_options_are_named():
    with pytest.raises(DeltaOCPError, match="branch must be"):
        point_inverse_kinematics((0.0, 0.0, 750.0), branch=0)
    with pytest.raises(DeltaOCPError, match="assembly must be"):
        point_inverse_kinematics((0.0, 0.0, 750.0), assembly=2)
