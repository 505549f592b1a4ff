"""Feasible starts for free: shapes of the time vector, each scaled exactly.

Scaling every duration by lambda divides derivative r by lambda^r and leaves the path
(and so the joint range) unchanged (:mod:`delta_ocp.check.scaling`). For any shape d
of the time vector, lambda(d) = max(v-ratio, sqrt(a-ratio), cbrt(j-ratio)) at d gives
the fastest timing lambda d of that shape that meets the rate limits, up or down. One
batched exact evaluation of many shapes therefore yields many certified time vectors,
and the cheapest is a start close to the optimum, with its critical points close to
the final ones: the exchange loop from it typically needs one or two IPOPT rounds.

Two pools of shapes (the second is optional, ``n_rate_shapes``):

- **random shapes**, uniform in the time box: unbiased, good on short paths;
- **rate shapes**, from the knots: segment k lasts as long as its slowest joint needs
  to cover its own rise at the rate limits, max_j max(|dq_kj| / v_j, sqrt(|dq_kj| /
  a_j), cbrt(|dq_kj| / j_j)), the two end segments (rest to rest) half as long again,
  plus jittered copies. Measured by ``benchmarks/bench_ipopt.py`` (start total over the
  certified optimum): random shapes 1.02-1.09 at 4 segments, 1.2-1.3 at 8, 1.6-1.7 at
  12 and 16; rate shapes 1.001-1.03, 1.04-1.08 and 1.09-1.10 up to 12 segments, but on
  the two 16-segment tasks none of them certified after clipping. Both are near starts
  on the limit surface; they do not replace the raw upper-bound and random starts,
  whose infeasible paths reach basins the near starts miss (see :mod:`.segment_nlp.solve`).

A scaled time outside the box is clipped; that changes the shape, so the scaled and
clipped vector is scaled again (``RESCALE_PASSES`` times), and only the exact
checker's verdict on the final vector counts.
"""

from __future__ import annotations

import numpy as np

from ..check.scaling import SCALE_MARGIN
from ..errors import DeltaOCPError
from ..problem import SegmentTimeProblem
from .options import OptionsError, check_bool, check_int

__all__ = [
    "DEFAULT_SCALED_SAMPLES",
    "FALLBACK_RANDOM_STARTS",
    "FALLBACK_STREAM",
    "RATE_STREAM",
    "SAMPLE_STREAM",
    "START_INTEGER_RANGES",
    "check_start_vectors",
    "fallback_start_rows",
    "rate_shape_starts",
    "rate_shapes",
    "scaled_sample_starts",
    "start_rows",
    "validate_start_policy",
]

#: Random shapes per solve: one batched exact evaluation (about a millisecond at 4 segments).
DEFAULT_SCALED_SAMPLES = 256

#: Seed streams of the random and the rate shapes, apart from the random starts', and of
#: the fallback starts of both solvers (:func:`fallback_start_rows`): one registry, so no
#: two collide.
SAMPLE_STREAM = 1
RATE_STREAM = 2
FALLBACK_STREAM = 3

#: Uniform random starts a solver adds when its default starts give no answer it trusts
#: (the SQP: no point certified; IPOPT: no run it solved certified, and the task is not
#: shown infeasible).
FALLBACK_RANDOM_STARTS = 8

#: Caps on the start policy's integer options (the ipopt and sqp options share them), so
#: that a typo cannot ask for millions of starts.
START_INTEGER_RANGES = {
    "n_random_starts": (0, 10_000),
    "n_scaled_samples": (0, 100_000),
    "n_rate_shapes": (0, 100_000),
    "n_fallback_starts": (0, 10_000),
}

#: Extra scale-and-clip passes after the first (a clipped time changes the shape).
RESCALE_PASSES = 2

#: Relative jitter of the rate shapes' copies: each time times U(1 - w, 1 + w).
RATE_JITTER = 0.3

#: End segments start and stop at rest: a quartic ramp needs about this much more time.
END_SEGMENT_FACTOR = 1.5


def _exact_scales(problem: SegmentTimeProblem, shapes: np.ndarray) -> np.ndarray:
    """Return lambda (B,) that puts the largest rate ratio of each shape at 1 (NaN: none)."""
    # Scaling keeps the path (no joint range); the check alone (no unlimited peaks).
    check = problem.evaluate(shapes, joint_range=False, unlimited_peaks=False).check
    per_order = (
        check.velocity_ratio,
        np.sqrt(check.acceleration_ratio),
        np.cbrt(check.jerk_ratio),
    )
    scale = np.fmax.reduce(np.stack(per_order), axis=0)  # NaN only where nothing is limited
    scale = np.where(np.isnan(scale), 1.0, scale)
    return scale * (1.0 + SCALE_MARGIN)


def _cheapest_scaled(problem: SegmentTimeProblem, shapes: np.ndarray, tolerance: float):
    """Scale and clip every shape (``RESCALE_PASSES`` more times); the cheapest certified (1, n)."""
    lower, upper = problem.time_bounds_s
    scaled = np.clip(shapes * _exact_scales(problem, shapes)[:, None], lower, upper)
    for _ in range(RESCALE_PASSES):
        scaled = np.clip(scaled * _exact_scales(problem, scaled)[:, None], lower, upper)
    violation = problem.evaluate(scaled, unlimited_peaks=False).check.max_violation
    totals = np.where(violation <= tolerance, scaled.sum(axis=1), np.inf)
    best = int(np.argmin(totals))
    return scaled[best : best + 1] if np.isfinite(totals[best]) else np.zeros((0, shapes.shape[1]))


def scaled_sample_starts(
    problem: SegmentTimeProblem,
    rng: np.random.Generator,
    n_samples: int,
    tolerance: float,
) -> np.ndarray:
    """Return the cheapest certified scaled random shape, shape (1, n), or (0, n) if none.

    The shapes are the upper-bound vector and ``n_samples - 1`` draws uniform in the
    time box.
    """
    n = problem.n_segments
    lower, upper = problem.time_bounds_s
    shapes = np.vstack([np.full((1, n), upper), rng.uniform(lower, upper, (n_samples - 1, n))])
    return _cheapest_scaled(problem, shapes, tolerance)


def rate_shapes(problem: SegmentTimeProblem, rng: np.random.Generator, n_samples: int):
    """Return (n_samples, n) shapes: the knots' own timing, its square root, jittered copies.

    The square root (of the timing normalised to its largest segment) evens the
    segments out: it is the better shape when short rises sit between long ones.
    """
    rise = np.abs(np.diff(problem.knots_rad, axis=0))  # (n, J)
    need = np.zeros(problem.n_segments)
    for order in problem.limits.active_orders:
        bound = np.asarray(problem.limits.by_order(order), dtype=float)
        need = np.maximum(need, np.max((rise / bound) ** (1.0 / order), axis=1))
    need[[0, -1]] *= END_SEGMENT_FACTOR
    # A segment with no rise still needs time to carry its neighbours' velocity.
    base = np.maximum(need, 1e-3 * np.max(need)) if np.max(need) > 0 else np.ones_like(need)
    even = np.sqrt(base / np.max(base))
    jitter = rng.uniform(1.0 - RATE_JITTER, 1.0 + RATE_JITTER, (max(n_samples - 2, 0), base.size))
    return np.vstack([base, even, base * jitter])[:n_samples]


def rate_shape_starts(
    problem: SegmentTimeProblem,
    rng: np.random.Generator,
    n_samples: int,
    tolerance: float,
) -> np.ndarray:
    """Return the cheapest certified scaled rate shape, shape (1, n), or (0, n) if none."""
    return _cheapest_scaled(problem, rate_shapes(problem, rng, n_samples), tolerance)


def start_rows(
    problem: SegmentTimeProblem,
    starts=None,
    *,
    seed: int | None,
    n_scaled_samples: int,
    n_rate_shapes: int,
    include_upper_start: bool,
    n_random_starts: int,
    tolerance: float,
) -> np.ndarray:
    """Return the multi-start's initial time vectors (k, n), near starts first.

    In order: the cheapest certified scaled random shape (``default_rng([seed, 1])``),
    the cheapest scaled rate shape (``default_rng([seed, 2])``), the upper bounds,
    ``n_random_starts`` uniform draws (``default_rng(seed)``), then ``starts``. The
    IPOPT and the SQP solvers share it, so one seed gives both the same starts. When
    the near starts were asked for and none certified and nothing else is left, the
    upper bounds stand in.
    """
    n = problem.n_segments
    lower, upper = problem.time_bounds_s
    rows = []
    for count, stream, pool in (
        (n_scaled_samples, SAMPLE_STREAM, scaled_sample_starts),
        (n_rate_shapes, RATE_STREAM, rate_shape_starts),
    ):
        if count > 0:
            rng = np.random.default_rng(None if seed is None else [seed, stream])
            rows.append(pool(problem, rng, count, tolerance))
    if include_upper_start:
        rows.append(np.full((1, n), upper))
    if n_random_starts > 0:
        rng = np.random.default_rng(seed)
        rows.append(rng.uniform(lower, upper, size=(n_random_starts, n)))
    if starts is not None:
        supplied = np.atleast_2d(np.asarray(starts, dtype=float))
        if supplied.ndim != 2 or supplied.shape[1] != n or not np.all(np.isfinite(supplied)):
            raise DeltaOCPError(
                f"starts must have shape (k, {n}) and be finite, got shape {supplied.shape}"
            )
        rows.append(supplied)
    rows = [r for r in rows if r.size]
    if not rows and n_scaled_samples + n_rate_shapes > 0:  # no near start certified
        rows.append(np.full((1, n), upper))
    if not rows:
        raise DeltaOCPError(
            "no start: n_scaled_samples=0, n_rate_shapes=0, include_upper_start=False, "
            "n_random_starts=0, starts=None"
        )
    return np.concatenate(rows, axis=0)


def check_start_vectors(starts):
    """Return user-given start vectors as a tuple of tuples (None stays None); raise if bad."""
    if starts is None:
        return None
    try:
        rows = np.atleast_2d(np.asarray(starts, dtype=float))
    except (TypeError, ValueError) as exc:
        raise OptionsError(f"starts must be a list of time vectors, got {starts!r}") from exc
    if rows.ndim != 2 or rows.size == 0 or not np.all(np.isfinite(rows) & (rows > 0.0)):
        raise OptionsError(f"starts must be a list of finite positive time vectors, got {starts!r}")
    return tuple(tuple(float(v) for v in row) for row in rows)


def validate_start_policy(options) -> None:
    """Validate, in place, the start-policy fields of a frozen options record.

    The fields are those of :func:`start_rows`: ``starts``, ``n_scaled_samples``,
    ``n_rate_shapes``, ``include_upper_start`` and ``n_random_starts`` (the ipopt and
    sqp options), ``n_fallback_starts`` (:func:`fallback_start_rows`) and
    ``segment_probes`` (:mod:`.segment_probes`). Raises OptionsError naming the field, or
    when no start is left.
    """
    set_ = object.__setattr__
    for name, (low, high) in START_INTEGER_RANGES.items():
        set_(options, name, check_int(name, getattr(options, name), minimum=low, maximum=high))
    set_(
        options,
        "include_upper_start",
        check_bool("include_upper_start", options.include_upper_start),
    )
    set_(options, "segment_probes", check_bool("segment_probes", options.segment_probes))
    set_(options, "starts", check_start_vectors(options.starts))
    no_start = options.n_scaled_samples == options.n_rate_shapes == options.n_random_starts == 0
    if no_start and options.starts is None and not options.include_upper_start:
        raise OptionsError(
            "no start: n_scaled_samples = 0, n_rate_shapes = 0, include_upper_start = "
            "false, n_random_starts = 0 and no starts"
        )


def fallback_start_rows(
    problem, seed: int | None, count: int = FALLBACK_RANDOM_STARTS
) -> np.ndarray:
    """``count`` uniform draws in the time box, (count, n), on their own seed stream
    (``default_rng([seed, FALLBACK_STREAM])``, apart from those of :func:`start_rows`).

    The SQP and IPOPT draw the same rows for a seed, so either fallback starts where the
    other's would.
    """
    rng = np.random.default_rng(None if seed is None else [seed, FALLBACK_STREAM])
    lower, upper = problem.time_bounds_s
    return rng.uniform(lower, upper, size=(int(count), problem.n_segments))
