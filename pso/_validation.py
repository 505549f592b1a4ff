"""Small argument checkers shared by the records of this package.

Every checker raises ``ValueError`` (or ``TypeError`` for a wrong type) with a message
naming the field and the offending value, e.g. ``"n_particles must be >= 2, got 1"``.
"""

import math
import numbers
from collections.abc import Iterable


def check_int(name: str, value: object, *, minimum: int, maximum: int | None = None) -> int:
    """Return ``value`` as an ``int`` after checking it is an integer in [minimum, maximum]."""
    # bool is an Integral subclass; True particles is a bug, not 1 particle.
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value}")
    return int(value)


def check_real(
    name: str,
    value: object,
    *,
    minimum: float | None = None,
    strictly_positive: bool = False,
) -> float:
    """Return ``value`` as a finite ``float``, optionally bounded from below."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    # Messages use the float, not repr(value), so NumPy scalars read "1.0", not "np.float64(1.0)".
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x!r}")
    if strictly_positive and x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {x!r}")
    if minimum is not None and x < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {x!r}")
    return x


def check_choice(name: str, value: object, choices: Iterable[str]) -> str:
    """Check that ``value`` is one of the allowed string ``choices``."""
    allowed = tuple(choices)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return str(value)
