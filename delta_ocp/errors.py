"""Exceptions raised by delta_ocp; each message names the field or point and the value."""


class DeltaOCPError(ValueError):
    """Base class of the package's input errors (a ValueError, so callers may catch either)."""


class UnreachablePointError(DeltaOCPError):
    """A Cartesian point that an arm cannot reach (no real inverse-kinematics root)."""


class JointLimitError(DeltaOCPError):
    """A joint angle outside the geometry's joint range."""


class SingularityError(DeltaOCPError):
    """A configuration at (or numerically too close to) a kinematic singularity."""


class DegreeSequenceError(DeltaOCPError):
    """A polynomial degree sequence whose unknowns do not match its conditions."""
