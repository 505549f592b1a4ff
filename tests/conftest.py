"""Shared, independent references for the kinematics, spline and peak tests.

Nothing here calls the code under test: the spline reference builds the paper's
Eq. (11) system directly in local time tau (not the package's normalised-time
A0/A1/A2 structure), the dense sampler evaluates plain polynomials with
numpy.polynomial, and the independent feasibility margins find every extreme from
numpy.polynomial roots.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import settings
from numpy.polynomial import polynomial as P

from experiments.blas_threads import pin_blas_threads

# Before CasADi loads (nothing above imports it): this process runs CasADi's OpenBLAS on
# one thread like the runner's workers, so in-process solves and workers' rows follow the
# same IPOPT path whatever the test order and the machine's cores. A pin after that
# OpenBLAS has run threaded does not restore the one-thread path (blas_threads.py).
pin_blas_threads()

# Property tests draw their examples from a fixed seed by default, so every run (CI
# included) tests the same cases; HYPOTHESIS_PROFILE=explore searches afresh each run.
settings.register_profile("deterministic", derandomize=True, database=None)
settings.register_profile("explore", max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))


def _tau_row(degree: int, order: int, tau: float) -> np.ndarray:
    """d^order/dtau^order of [1, tau, ..., tau^degree] at tau."""
    return np.array(
        [math.perm(m, order) * tau ** (m - order) if m >= order else 0.0 for m in range(degree + 1)]
    )


def reference_local_coefficients(knots_rad, segment_times_s, degrees) -> list[np.ndarray]:
    """Solve the paper's Eq. (11) in local time; list of (d_k + 1, J), lowest power first."""
    knots = np.asarray(knots_rad, dtype=float)
    times = np.asarray(segment_times_s, dtype=float)
    n = len(degrees)
    offsets = np.concatenate([[0], np.cumsum([d + 1 for d in degrees])])
    size = int(offsets[-1])
    rows, rhs = [], []

    def condition(entries, value):
        row = np.zeros(size)
        for seg, order, tau, sign in entries:
            row[offsets[seg] : offsets[seg + 1]] += sign * _tau_row(degrees[seg], order, tau)
        rows.append(row)
        rhs.append(value)

    zero = np.zeros(knots.shape[1])
    condition([(0, 0, 0.0, 1.0)], knots[0])
    condition([(0, 1, 0.0, 1.0)], zero)
    condition([(0, 2, 0.0, 1.0)], zero)
    for k in range(1, n):
        left, right = k - 1, k
        condition([(left, 0, times[left], 1.0)], knots[k])
        condition([(right, 0, 0.0, 1.0)], knots[k])
        for order in (1, 2):
            condition([(left, order, times[left], 1.0), (right, order, 0.0, -1.0)], zero)
    condition([(n - 1, 0, times[-1], 1.0)], knots[n])
    condition([(n - 1, 1, times[-1], 1.0)], zero)
    condition([(n - 1, 2, times[-1], 1.0)], zero)
    assert len(rows) == size, "reference system is not square"
    flat = np.linalg.solve(np.array(rows), np.array(rhs))
    return [flat[offsets[k] : offsets[k + 1]] for k in range(n)]


def dense_abs_max(coeffs_lowest_first: np.ndarray, order: int, num: int) -> np.ndarray:
    """max over s in linspace(0, 1, num) of |p^(order)(s)|; coeffs (D + 1, K) -> (K,)."""
    derivative = P.polyder(coeffs_lowest_first, order, axis=0)
    s = np.linspace(0.0, 1.0, num)
    return np.max(np.abs(P.polyval(s, derivative, tensor=True)), axis=-1)


@pytest.fixture(scope="session")
def reference_spline():
    """The independent local-time Eq. (11) solver."""
    return reference_local_coefficients


@pytest.fixture(scope="session")
def dense_max():
    """The independent dense sampler of |p^(r)| on [0, 1]."""
    return dense_abs_max


def _extremes(poly: np.ndarray, duration: float) -> tuple[float, float]:
    """(min, max) of a polynomial in tau on [0, duration]: end points and real critical points."""
    points = [0.0, duration]
    slope = P.polyder(poly)
    if slope.size > 1 and np.any(slope[1:] != 0.0):
        roots = P.polyroots(slope)
        real = roots[np.abs(roots.imag) <= 1e-9 * max(1.0, duration)].real
        points += [r for r in real if 0.0 < r < duration]
    values = P.polyval(np.array(points), poly)
    return float(np.min(values)), float(np.max(values))


def independent_margins(problem, times_s) -> np.ndarray:
    """Relative margins (>= 0: met) of every rate limit and the joint range, one per row.

    Rows: per segment and joint, the range margins (angle - lower, upper - angle) / width
    and 1 - peak / limit for each limited order. Local-time coefficients from
    :func:`reference_local_coefficients`; extremes from the roots of the derivative.
    """
    times = np.asarray(times_s, dtype=float)
    pieces = reference_local_coefficients(problem.knots_rad, times, problem.degrees)
    lower, upper = problem.geometry.joint_limits_rad
    width = upper - lower
    margins = []
    for duration, coefficients in zip(times, pieces, strict=True):
        for joint in range(coefficients.shape[1]):
            poly = coefficients[:, joint]
            low, high = _extremes(poly, duration)
            margins += [(low - lower) / width, (upper - high) / width]
            for order in problem.limits.active_orders:
                low, high = _extremes(P.polyder(poly, order), duration)
                limit = problem.limits.by_order(order)[joint]
                margins.append(1.0 - max(abs(low), abs(high)) / limit)
    return np.array(margins)


def independent_violation(problem, times_s) -> float:
    """Largest relative excess over the rate limits and the joint range (<= 0: feasible)."""
    return float(-np.min(independent_margins(problem, times_s)))
