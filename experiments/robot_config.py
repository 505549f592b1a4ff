"""The [robot] table of a config: the Delta geometry, mm and degrees (a table edge)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from delta_ocp import DeltaGeometry

from .config_fields import ConfigError, _check_keys, _number, _numbers, load_toml

__all__ = ["RobotConfig", "parse_robot"]


@dataclass(frozen=True)
class RobotConfig:
    """Delta robot geometry, mm and degrees (defaults: the paper's robot)."""

    base_radius_mm: float = 205.0
    effector_radius_mm: float = 50.0
    upper_arm_mm: float = 400.0
    lower_arm_mm: float = 1000.0
    joint_limits_deg: tuple[float, float] = (-40.0, 80.0)
    arm_angles_deg: tuple[float, float, float] = (0.0, 120.0, 240.0)

    def geometry(self) -> DeltaGeometry:
        """Return the :class:`DeltaGeometry` (radians inside)."""
        return DeltaGeometry.from_degrees(
            self.base_radius_mm,
            self.effector_radius_mm,
            self.upper_arm_mm,
            self.lower_arm_mm,
            arm_angles_deg=self.arm_angles_deg,
            joint_limits_deg=self.joint_limits_deg,
        )


def parse_robot(text: str) -> RobotConfig:
    """Return the validated [robot] table of TOML ``text`` (the rest is not checked)."""
    data = load_toml(text)
    return _robot(data.get("robot", {}))


def _robot(table) -> RobotConfig:
    fields = {f.name for f in dataclasses.fields(RobotConfig)}
    _check_keys("robot", table, required=set(), allowed=fields)
    values = {}
    for key in ("base_radius_mm", "upper_arm_mm", "lower_arm_mm"):
        if key in table:
            values[key] = _number(f"robot.{key}", table[key], positive=True)
    if "effector_radius_mm" in table:
        values["effector_radius_mm"] = _number(
            "robot.effector_radius_mm", table["effector_radius_mm"]
        )
        if values["effector_radius_mm"] < 0.0:
            raise ConfigError(
                f"robot.effector_radius_mm must be >= 0, got {values['effector_radius_mm']:g}"
            )
    if "joint_limits_deg" in table:
        low, high = _numbers("robot.joint_limits_deg", table["joint_limits_deg"], 2)
        if not low < high:
            raise ConfigError(f"robot.joint_limits_deg must have lower < upper, got {[low, high]}")
        values["joint_limits_deg"] = (low, high)
    if "arm_angles_deg" in table:
        values["arm_angles_deg"] = _numbers("robot.arm_angles_deg", table["arm_angles_deg"], 3)
    return RobotConfig(**values)
