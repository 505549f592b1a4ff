r"""Coefficient schedules ``(w, c1, c2)`` as functions of the iteration number.

Notation: ``n`` is the iteration number and ``N`` the maximum number of iterations. The
optimiser's ``k``-th velocity update (``k = 1..N``) uses ``n = k - 1``, so the first update
uses the ``n = 0`` values and ``n = N`` is the limit the schedule is heading to (it is
reached by the formulas but no update is performed with it). This is the usual
``for n in range(N)`` reading of "current iteration number".

Improved PSO (Liu et al. 2020, Int J Adv Manuf Technol 107:1091, Eq. (19)-(21))::

    w(n)  = w_max - (w_max - w_min) * n / N
    c1(n) = 2 sin^2(pi/2 * (1 - n/N))
    c2(n) = 2 sin^2(pi * n / (2 N))

The paper prints ``c1 = 2 sin^2(pi/2 (1 - 1/N))``, which does not depend on ``n`` and
so would make ``c1`` a constant, contradicting the text ("both learning factors change
with the iteration"). We read it as the typo it is and use ``n/N``. With this reading
``c1 + c2 = 2`` for every ``n`` (because ``sin^2(pi/2 - a) = cos^2 a``): the swarm
shifts smoothly from cognitive (``c1 = 2, c2 = 0``) to social (``c1 = 0, c2 = 2``).
"""

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pso._validation import check_int, check_real

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Coefficients:
    """PSO coefficients for one velocity update.

    Parameters
    ----------
    w : float
        Inertia weight.
    c1 : float
        Cognitive learning factor (pull towards the personal best).
    c2 : float
        Social learning factor (pull towards the global best).
    """

    w: float
    c1: float
    c2: float

    def __post_init__(self) -> None:
        for name in ("w", "c1", "c2"):
            object.__setattr__(self, name, check_real(name, getattr(self, name)))


class Schedule(Protocol):
    """Anything that maps ``(n, N)`` to the :class:`Coefficients` of update ``n``.

    ``table(N)`` gives the same values for all updates ``n = 0..N-1`` at once (the
    optimiser computes the whole schedule before its loop).
    """

    def __call__(self, n: int, n_iterations: int) -> Coefficients: ...

    def table(self, n_iterations: int) -> tuple[FloatArray, FloatArray, FloatArray]: ...


def _progress(n: ArrayLike, n_iterations: int) -> FloatArray:
    """Return ``n / N`` after checking ``0 <= n <= N``."""
    big_n = check_int("n_iterations", n_iterations, minimum=1)
    n_arr = np.asarray(n, dtype=np.float64)
    if np.any(~((n_arr >= 0) & (n_arr <= big_n))):
        raise ValueError(f"n must be in [0, n_iterations={big_n}], got {n!r}")
    return n_arr / big_n


def _scalar_or_array(x: FloatArray) -> float | FloatArray:
    return float(x) if x.ndim == 0 else x


def linear_inertia(
    n: ArrayLike, n_iterations: int, w_max: float, w_min: float
) -> float | FloatArray:
    """Linearly decreasing inertia ``w_max - (w_max - w_min) n / N`` (paper Eq. (19)).

    Parameters
    ----------
    n : int or array_like of int
        Iteration number(s), ``0 <= n <= N``.
    n_iterations : int
        ``N >= 1``.
    w_max, w_min : float
        Values at ``n = 0`` and ``n = N``.

    Returns
    -------
    float or ndarray
        Same shape as ``n``.
    """
    t = _progress(n, n_iterations)
    # Convex-combination form: exactly w_max at t = 0 and exactly w_min at t = 1.
    return _scalar_or_array((1.0 - t) * w_max + t * w_min)


def sine_squared_cognitive(n: ArrayLike, n_iterations: int) -> float | FloatArray:
    """Cognitive factor ``c1 = 2 sin^2(pi/2 (1 - n/N))`` (paper Eq. (20), typo fixed).

    Decreases from 2 at ``n = 0`` to 0 at ``n = N``. See the module docstring for why
    the paper's ``1 - 1/N`` is read as ``1 - n/N``.
    """
    t = _progress(n, n_iterations)
    return _scalar_or_array(2.0 * np.sin(0.5 * math.pi * (1.0 - t)) ** 2)


def sine_squared_social(n: ArrayLike, n_iterations: int) -> float | FloatArray:
    """Social factor ``c2 = 2 sin^2(pi n / (2 N))`` (paper Eq. (21)).

    Increases from 0 at ``n = 0`` to 2 at ``n = N``.
    """
    t = _progress(n, n_iterations)
    return _scalar_or_array(2.0 * np.sin(0.5 * math.pi * t) ** 2)


@dataclass(frozen=True)
class ImprovedSchedule:
    """Time-varying schedule of the improved PSO (linear ``w``, sine-squared ``c1, c2``).

    Parameters
    ----------
    w_max : float, default 0.9
        Inertia at ``n = 0``. The paper gives no value; 0.9 -> 0.4 is the classic
        linearly-decreasing-inertia range of Shi & Eberhart (1998/1999).
    w_min : float, default 0.4
        Inertia at ``n = N``; ``0 <= w_min <= w_max``.
    """

    w_max: float = 0.9
    w_min: float = 0.4

    def __post_init__(self) -> None:
        w_max = check_real("w_max", self.w_max)
        w_min = check_real("w_min", self.w_min, minimum=0.0)
        if w_min > w_max:
            raise ValueError(f"w_min must be <= w_max={w_max}, got {w_min}")
        object.__setattr__(self, "w_max", w_max)
        object.__setattr__(self, "w_min", w_min)

    def __call__(self, n: int, n_iterations: int) -> Coefficients:
        """Coefficients of update ``n`` out of ``N = n_iterations``."""
        return Coefficients(
            w=linear_inertia(n, n_iterations, self.w_max, self.w_min),
            c1=sine_squared_cognitive(n, n_iterations),
            c2=sine_squared_social(n, n_iterations),
        )

    def table(self, n_iterations: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(w, c1, c2)`` of every update ``n = 0..N-1``, each of shape (N,)."""
        n = np.arange(check_int("n_iterations", n_iterations, minimum=1))
        return (
            np.asarray(linear_inertia(n, n_iterations, self.w_max, self.w_min)),
            np.asarray(sine_squared_cognitive(n, n_iterations)),
            np.asarray(sine_squared_social(n, n_iterations)),
        )


@dataclass(frozen=True)
class ConstantSchedule:
    """Constant coefficients of the standard PSO baseline.

    Parameters
    ----------
    w : float, default 0.7298
        Inertia. Default: Clerc-Kennedy constriction ``chi = 0.7298`` for ``phi = 4.1``.
    c1, c2 : float, default 1.49618
        Learning factors ``chi * phi / 2 = 0.7298 * 2.05`` (Clerc & Kennedy 2002),
        the convergent parameter set recommended by Eberhart & Shi (2000).
    """

    w: float = 0.7298
    c1: float = 1.49618
    c2: float = 1.49618

    def __post_init__(self) -> None:
        object.__setattr__(self, "w", check_real("w", self.w))
        object.__setattr__(self, "c1", check_real("c1", self.c1, minimum=0.0))
        object.__setattr__(self, "c2", check_real("c2", self.c2, minimum=0.0))

    def __call__(self, n: int, n_iterations: int) -> Coefficients:
        """Same coefficients for every ``n`` (``n`` is still range-checked)."""
        _progress(n, n_iterations)
        return Coefficients(w=self.w, c1=self.c1, c2=self.c2)

    def table(self, n_iterations: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(w, c1, c2)`` of every update ``n = 0..N-1``, each of shape (N,)."""
        big_n = check_int("n_iterations", n_iterations, minimum=1)
        return (np.full(big_n, self.w), np.full(big_n, self.c1), np.full(big_n, self.c2))


def coefficient_sequence(schedule: Schedule, n_iterations: int) -> list[Coefficients]:
    """The :class:`Coefficients` of updates ``n = 0..N-1``, from one ``schedule.table(N)``.

    Equivalent to ``[schedule(n, N) for n in range(N)]`` but vectorised: the table is
    validated once as a whole instead of once per update.

    Raises
    ------
    ValueError
        If the table does not have shape (N,) per coefficient or holds a non-finite value.
    """
    big_n = check_int("n_iterations", n_iterations, minimum=1)
    columns = {}
    for name, values in zip(("w", "c1", "c2"), schedule.table(big_n), strict=True):
        arr = np.asarray(values, dtype=np.float64)
        if arr.shape != (big_n,):
            raise ValueError(f"schedule table {name} must have shape ({big_n},), got {arr.shape}")
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"{name} must be finite, got {float(arr[i])!r} at n={i}")
        columns[name] = arr.tolist()
    sequence = []
    for w, c1, c2 in zip(columns["w"], columns["c1"], columns["c2"], strict=True):
        # Already checked above (finite Python floats): skip the per-record check_real.
        coefficients = object.__new__(Coefficients)
        coefficients.__dict__.update(w=w, c1=c1, c2=c2)
        sequence.append(coefficients)
    return sequence
