"""Exact time scaling: slowing a motion by lambda divides derivative r by lambda^r.

Scaling every duration by lambda >= 1 leaves the normalised coefficients and the
path unchanged, so with lambda = max(1, v-ratio, sqrt(a-ratio), cbrt(j-ratio)) the
slowed motion meets every rate limit exactly. The joint range and the key points
are properties of the path, not of the timing: scaling cannot repair them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SCALE_MARGIN", "certify_by_scaling", "scaling_factor"]

#: Relative margin added to the scaling factor so rounding cannot leave a 1e-16 excess.
SCALE_MARGIN = 1e-12


def scaling_factor(velocity_ratio, acceleration_ratio, jerk_ratio) -> float:
    """Return the smallest lambda >= 1 (plus the rounding margin) that makes the rates feasible.

    Ratios are peak / limit (NaN where not limited). Returns 1 when no rate exceeds.
    """
    factors = [1.0]
    for order, ratio in zip(
        (1, 2, 3), (velocity_ratio, acceleration_ratio, jerk_ratio), strict=True
    ):
        if np.isfinite(ratio) and ratio > 1.0:
            factors.append(float(ratio) ** (1.0 / order))
    scale = max(factors)
    return 1.0 if scale == 1.0 else scale * (1.0 + SCALE_MARGIN)


#: Stretch factors tried for the segments below their upper bound when a uniform scaling
#: would leave the box: geometric from lambda up to the largest that keeps one free.
_PARTIAL_STEPS = 24


def certify_by_scaling(
    problem, times_s, *, tolerance: float = 1e-9
) -> tuple[np.ndarray, float, bool]:
    """Return (times (n,), lambda, certified) after the exact uniform time scaling.

    When ``certified`` the returned times pass ``problem.evaluate`` with max_violation <=
    tolerance and lie inside the time bounds; otherwise they are the input times (lambda
    is still the factor that would have been needed).

    If lambda times some segment exceeds its upper bound, those segments are held at the
    bound and only the others are stretched, by factors from lambda upwards. That
    changes the shape, so the exact argument no longer holds: each such candidate is
    accepted only if the exact checker passes it (the cheapest one that does).
    """
    times = np.asarray(times_s, dtype=float)
    lower, upper = problem.time_bounds_s
    check = problem.evaluate(times[None, :]).check
    if check.max_violation[0] <= 0.0:
        return times, 1.0, bool(np.all((times >= lower) & (times <= upper)))
    scale = scaling_factor(
        check.velocity_ratio[0], check.acceleration_ratio[0], check.jerk_ratio[0]
    )
    scaled = times * scale
    candidates = scaled[None, :] if np.all(scaled <= upper) else _held_at_upper(times, scale, upper)
    inside = np.all((candidates >= lower) & (candidates <= upper), axis=1)
    violation = problem.evaluate(candidates).check.max_violation
    passing = np.flatnonzero(inside & (violation <= tolerance))
    if passing.size == 0:
        return times, float(scale), False
    cheapest = passing[np.argmin(candidates[passing].sum(axis=1))]
    return candidates[cheapest], float(scale), True


def _held_at_upper(times: np.ndarray, scale: float, upper: float) -> np.ndarray:
    """Candidates (K, n): segments that lambda would push past ``upper`` held there, the
    others stretched by factors from lambda to the largest that keeps them inside."""
    free = times * scale < upper
    if not np.any(free):
        return np.full((1, times.size), upper)
    largest = float(np.min(upper / times[free]))
    factors = np.geomspace(scale, max(largest, scale), _PARTIAL_STEPS)
    candidates = np.where(free[None, :], times[None, :] * factors[:, None], upper)
    return np.minimum(candidates, upper)
