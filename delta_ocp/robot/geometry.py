"""Delta robot geometry: the frozen record every kinematic function takes."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from ..errors import DeltaOCPError

__all__ = ["PAPER_GEOMETRY", "DeltaGeometry"]

_DEFAULT_ARM_ANGLES_RAD = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)


@dataclass(frozen=True)
class DeltaGeometry:
    """Geometry of a 3-DOF rotary Delta robot.

    Conventions (those of the reference paper, which reproduce its Table 2):
    the base frame has its origin at the base centre and its z axis pointing
    from the base towards the workspace, so the effector works at z > 0 and a
    larger z is farther from the base (the paper's pick point z = 750 mm is
    "lifted" to z = 800 mm). Arm i lies in the vertical plane at azimuth
    ``arm_angles_rad[i]`` about z; its joint angle is 0 when the upper arm is
    horizontal and grows as the elbow swings towards positive z.

    Parameters
    ----------
    base_radius_mm : float
        R, base centre to shoulder axis.
    effector_radius_mm : float
        r, effector centre to wrist (lower-arm attachment).
    upper_arm_mm : float
        L1, shoulder to elbow (active arm).
    lower_arm_mm : float
        L2, elbow to wrist (parallelogram rod).
    arm_angles_rad : tuple of 3 floats
        Azimuth of each arm's plane about z.
    joint_limits_rad : tuple (lower, upper)
        Range of every joint angle, radians.
    """

    base_radius_mm: float
    effector_radius_mm: float
    upper_arm_mm: float
    lower_arm_mm: float
    arm_angles_rad: tuple[float, float, float] = _DEFAULT_ARM_ANGLES_RAD
    joint_limits_rad: tuple[float, float] = (math.radians(-40.0), math.radians(80.0))

    def __post_init__(self) -> None:
        for name in ("base_radius_mm", "upper_arm_mm", "lower_arm_mm"):
            _require_positive(name, getattr(self, name))
        radius = self.effector_radius_mm
        if not (
            isinstance(radius, numbers.Real)
            and not isinstance(radius, bool)
            and math.isfinite(radius)
            and radius >= 0.0
        ):
            raise DeltaOCPError(
                f"effector_radius_mm must be finite and >= 0, got {self.effector_radius_mm!r}"
            )
        gap_mm = self.base_radius_mm - self.effector_radius_mm
        if abs(gap_mm) >= self.upper_arm_mm + self.lower_arm_mm:
            raise DeltaOCPError(
                "geometry cannot close: |base_radius_mm - effector_radius_mm| = "
                f"{abs(gap_mm):g} must be < upper_arm_mm + lower_arm_mm = "
                f"{self.upper_arm_mm + self.lower_arm_mm:g}"
            )
        object.__setattr__(self, "arm_angles_rad", tuple(float(a) for a in self.arm_angles_rad))
        if len(self.arm_angles_rad) != 3 or not all(map(math.isfinite, self.arm_angles_rad)):
            raise DeltaOCPError(
                f"arm_angles_rad must be 3 finite angles, got {self.arm_angles_rad!r}"
            )
        object.__setattr__(self, "joint_limits_rad", tuple(float(v) for v in self.joint_limits_rad))
        low, high = (self.joint_limits_rad + (math.nan, math.nan))[:2]
        if len(self.joint_limits_rad) != 2 or not (math.isfinite(low) and math.isfinite(high)):
            raise DeltaOCPError(
                f"joint_limits_rad must be (lower, upper) finite, got {self.joint_limits_rad!r}"
            )
        if not low < high:
            raise DeltaOCPError(
                f"joint_limits_rad lower must be < upper, got {self.joint_limits_rad!r}"
            )

    @classmethod
    def from_degrees(
        cls,
        base_radius_mm: float,
        effector_radius_mm: float,
        upper_arm_mm: float,
        lower_arm_mm: float,
        *,
        arm_angles_deg: tuple[float, float, float] = (0.0, 120.0, 240.0),
        joint_limits_deg: tuple[float, float] = (-40.0, 80.0),
    ) -> DeltaGeometry:
        """Return a geometry built from angles given in degrees (the config's unit)."""
        return cls(
            base_radius_mm=base_radius_mm,
            effector_radius_mm=effector_radius_mm,
            upper_arm_mm=upper_arm_mm,
            lower_arm_mm=lower_arm_mm,
            arm_angles_rad=tuple(math.radians(a) for a in arm_angles_deg),
            joint_limits_rad=tuple(math.radians(a) for a in joint_limits_deg),
        )


def _require_positive(name: str, value: float) -> None:
    # numbers.Real admits NumPy scalars (np.float32 from an array is not a float);
    # bool is a Real too but never a length.
    if not (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value > 0.0
    ):
        raise DeltaOCPError(f"{name} must be a finite number > 0, got {value!r}")


#: The robot of the reference paper (Table 1 and Section 2.1).
PAPER_GEOMETRY = DeltaGeometry(
    base_radius_mm=205.0, effector_radius_mm=50.0, upper_arm_mm=400.0, lower_arm_mm=1000.0
)
