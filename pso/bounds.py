"""The search box ``lower <= x <= upper`` and the rules for particles that leave it."""

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

BoundHandling = Literal["absorb", "reflect"]
"""How a position that would leave the box is brought back.

``"absorb"``
    Clip the coordinate to the violated bound and set that velocity component to zero
    (the particle "sticks" to the wall and must be pulled off it by its attractors).
``"reflect"``
    Mirror the overshoot back into the box, as many times as needed, and reverse the
    velocity component once per mirror (an odd number of mirrors flips its sign).
"""

BOUND_HANDLINGS: tuple[str, ...] = get_args(BoundHandling)


@dataclass(frozen=True, eq=False)
class Box:
    """Axis-aligned search box.

    Parameters
    ----------
    lower, upper : array_like, shape (d,)
        Finite bounds with ``lower < upper`` elementwise. Stored as read-only float64 copies.

    Attributes
    ----------
    width : ndarray, shape (d,)
        ``upper - lower``.
    """

    lower: FloatArray
    upper: FloatArray

    def __post_init__(self) -> None:
        lower = _read_only_vector("lower", self.lower)
        upper = _read_only_vector("upper", self.upper)
        if lower.shape != upper.shape:
            raise ValueError(
                f"lower and upper must have the same shape, got {lower.shape} and {upper.shape}"
            )
        bad = np.flatnonzero(~(lower < upper))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"lower must be < upper elementwise, violated at index {i}: "
                f"lower={float(lower[i])!r}, upper={float(upper[i])!r}"
            )
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @property
    def dimension(self) -> int:
        """Number of decision variables ``d``."""
        return int(self.lower.shape[0])

    @property
    def width(self) -> FloatArray:
        """Box width per dimension, shape (d,)."""
        return self.upper - self.lower

    def contains(self, position: ArrayLike) -> NDArray[np.bool_]:
        """Elementwise-all test ``lower <= x <= upper`` for positions of shape (..., d)."""
        x = np.asarray(position, dtype=np.float64)
        return np.all((x >= self.lower) & (x <= self.upper), axis=-1)


def _read_only_vector(name: str, value: ArrayLike) -> FloatArray:
    try:
        arr = np.array(value, dtype=np.float64)  # copy: never alias a caller's buffer
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a 1-D array of floats, got {value!r}") from exc
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr
