"""Feasible starts for free: random shapes of the time vector, each scaled exactly.

Scaling every duration by lambda divides derivative r by lambda^r and leaves the path
(and so the joint range) unchanged (:mod:`delta_ocp.check.scaling`). For any shape d
of the time vector, lambda(d) = max(v-ratio, sqrt(a-ratio), cbrt(j-ratio)) at d gives
the fastest timing lambda d of that shape that meets the rate limits, up or down. One
batched exact evaluation of many shapes therefore yields many certified time vectors,
and the cheapest is a start close to the optimum, with its critical points close to
the final ones: the exchange loop from it typically needs one to three IPOPT rounds,
against three per start (times four starts) from the upper bounds and random points.
"""

from __future__ import annotations

import numpy as np

from ...check.scaling import SCALE_MARGIN
from ...problem import SegmentTimeProblem

__all__ = ["DEFAULT_SCALED_SAMPLES", "scaled_sample_starts"]

#: Shapes per solve: one batched exact evaluation (about a millisecond at 4 segments).
DEFAULT_SCALED_SAMPLES = 256


def _exact_scales(problem: SegmentTimeProblem, shapes: np.ndarray) -> np.ndarray:
    """Return lambda (B,) that puts the largest rate ratio of each shape at 1 (NaN: none)."""
    check = problem.evaluate(shapes).check
    per_order = (
        check.velocity_ratio,
        np.sqrt(check.acceleration_ratio),
        np.cbrt(check.jerk_ratio),
    )
    scale = np.fmax.reduce(np.stack(per_order), axis=0)  # NaN only where nothing is limited
    scale = np.where(np.isnan(scale), 1.0, scale)
    return scale * (1.0 + SCALE_MARGIN)


def scaled_sample_starts(
    problem: SegmentTimeProblem,
    rng: np.random.Generator,
    n_samples: int,
    tolerance: float,
) -> np.ndarray:
    """Return the cheapest certified scaled shape as a start, shape (1, n), or (0, n) if none.

    The shapes are the uniform vector and ``n_samples - 1`` draws uniform in the time box;
    each is scaled by its exact lambda, clipped into the bounds (a clipped time changes
    the shape, so only the exact checker's verdict counts) and checked in one batch.
    """
    n = problem.n_segments
    lower, upper = problem.time_bounds_s
    shapes = np.vstack([np.full((1, n), upper), rng.uniform(lower, upper, (n_samples - 1, n))])
    scaled = np.clip(shapes * _exact_scales(problem, shapes)[:, None], lower, upper)
    violation = problem.evaluate(scaled).check.max_violation
    totals = np.where(violation <= tolerance, scaled.sum(axis=1), np.inf)
    best = int(np.argmin(totals))
    return scaled[best : best + 1] if np.isfinite(totals[best]) else np.zeros((0, n))
