"""Delta robot geometry: the frozen record every kinematic function takes."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from ..errors import DeltaOCPError

__all__ = [
    "MAX_LENGTH_MM",
    "MIN_ARM_SEPARATION_RAD",
    "MIN_LENGTH_MM",
    "PAPER_GEOMETRY",
    "DeltaGeometry",
]

_DEFAULT_ARM_ANGLES_RAD = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)

#: Validated range of R, L1, L2 (and the upper bound of r), mm: a 0.1 mm micro-robot to a
#: 100 m one. The bounds keep every squared length (IK's a, b, c; FK's sphere radii) far
#: from float overflow and underflow, so no kinematic computation can produce inf or NaN.
MIN_LENGTH_MM = 0.1
MAX_LENGTH_MM = 1e5
#: Two arm planes closer than this would have their rods collide and make the three-sphere
#: intersection of forward kinematics ill-conditioned.
MIN_ARM_SEPARATION_RAD = math.radians(1.0)
#: Slack on the 180 deg gap rule, so that azimuths such as (0, 90, 180) deg, whose gap
#: is pi up to rounding, are accepted.
_GAP_SLACK_RAD = 1e-9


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
            _require_length(name, getattr(self, name), low=MIN_LENGTH_MM)
        _require_length("effector_radius_mm", self.effector_radius_mm, low=0.0)
        gap_mm = self.base_radius_mm - self.effector_radius_mm
        if abs(gap_mm) >= self.upper_arm_mm + self.lower_arm_mm:
            raise DeltaOCPError(
                "geometry cannot close: |base_radius_mm - effector_radius_mm| = "
                f"{abs(gap_mm):g} must be < upper_arm_mm + lower_arm_mm = "
                f"{self.upper_arm_mm + self.lower_arm_mm:g}"
            )
        object.__setattr__(self, "arm_angles_rad", _angles("arm_angles_rad", self.arm_angles_rad))
        _check_arm_angles(self.arm_angles_rad)
        object.__setattr__(
            self, "joint_limits_rad", _angles("joint_limits_rad", self.joint_limits_rad)
        )
        _check_joint_limits(self.joint_limits_rad)
        self._check_elbows_off_axis()

    def _check_elbows_off_axis(self) -> None:
        # FK intersects spheres about the elbows shifted by -r, whose horizontal
        # projections are rho_i (cos phi_i, sin phi_i) with rho = R - r + L1 cos(theta).
        # With rho > 0 for every angle in the joint range and the arms surrounding the
        # axis (_check_arm_angles), the three centres are never collinear.
        worst_cos = math.cos(max(abs(a) for a in self.joint_limits_rad))
        rho_mm = self.base_radius_mm - self.effector_radius_mm + self.upper_arm_mm * worst_cos
        if not rho_mm > 0.0:
            low, high = (math.degrees(a) for a in self.joint_limits_rad)
            raise DeltaOCPError(
                f"joint_limits_rad [{low:g}, {high:g}] deg let an elbow reach the central "
                f"axis (base_radius_mm - effector_radius_mm + upper_arm_mm cos(angle) = "
                f"{rho_mm:g} mm must stay > 0): forward kinematics is undefined there"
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


def _require_length(name: str, value: float, *, low: float) -> None:
    # numbers.Real admits NumPy scalars (np.float32 from an array is not a float);
    # bool is a Real too but never a length.
    if not (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and low <= value <= MAX_LENGTH_MM
    ):
        raise DeltaOCPError(
            f"{name} must be a number in [{low:g}, {MAX_LENGTH_MM:g}] mm, got {value!r}"
        )


def _angles(name: str, values) -> tuple[float, ...]:
    try:
        angles = tuple(float(a) for a in values)
    except (TypeError, ValueError):
        raise DeltaOCPError(f"{name} must be a sequence of numbers, got {values!r}") from None
    if not all(math.isfinite(a) for a in angles):
        raise DeltaOCPError(f"{name} must be finite, got {angles!r}")
    return angles


def _check_arm_angles(angles: tuple[float, ...]) -> None:
    """Require 3 azimuths within one turn of 0 whose circular gaps lie in [1 deg, 180 deg].

    Gaps <= 180 deg mean the arms surround the central axis (no half-plane holds all
    three); with the shifted elbows off the axis this keeps FK's sphere centres
    non-collinear. Distinct azimuths alone do not: at (0, 30, 60) deg one line can cross
    all three arm planes, and FK has no unique solution there.
    """
    degrees = [round(math.degrees(a), 9) for a in angles]
    if len(angles) != 3 or not all(abs(a) <= 2.0 * math.pi for a in angles):
        raise DeltaOCPError(
            f"arm_angles_rad must be 3 angles in [-360, 360] deg, got {degrees} deg"
        )
    turn = 2.0 * math.pi
    ordered = sorted(a % turn for a in angles)
    gaps = [ordered[1] - ordered[0], ordered[2] - ordered[1], ordered[0] + turn - ordered[2]]
    if min(gaps) < MIN_ARM_SEPARATION_RAD - _GAP_SLACK_RAD:
        raise DeltaOCPError(
            f"arm_angles_rad {degrees} deg must be distinct modulo 360 deg, at least "
            f"{math.degrees(MIN_ARM_SEPARATION_RAD):g} deg apart"
        )
    if max(gaps) > math.pi + _GAP_SLACK_RAD:
        raise DeltaOCPError(
            f"arm_angles_rad {degrees} deg leave a gap of {math.degrees(max(gaps)):g} deg: "
            "the arms must surround the axis (every gap between neighbours <= 180 deg)"
        )


def _check_joint_limits(limits: tuple[float, ...]) -> None:
    degrees = [round(math.degrees(a), 9) for a in limits]
    # IK returns 2 atan(t) in (-180, 180) deg, so a wider range would be meaningless.
    if len(limits) != 2 or not all(abs(a) <= math.pi for a in limits):
        raise DeltaOCPError(
            f"joint_limits_rad must be (lower, upper) in [-180, 180] deg, got {degrees} deg"
        )
    if not limits[0] < limits[1]:
        raise DeltaOCPError(f"joint_limits_rad lower must be < upper, got {degrees} deg")


#: The robot of the reference paper (Table 1 and Section 2.1).
PAPER_GEOMETRY = DeltaGeometry(
    base_radius_mm=205.0, effector_radius_mm=50.0, upper_arm_mm=400.0, lower_arm_mm=1000.0
)
