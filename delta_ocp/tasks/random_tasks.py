"""Seeded random pick-and-place gate tasks over the reachable workspace of a geometry.

A task is the gate path of :func:`~delta_ocp.tasks.gate_path.gate_path` (pick, lifted
pick, mid point, above place, place) with pick and place drawn in a box, lift and
mid-point rise drawn in ranges, and optionally extra via points on the gate's legs
(the straight pieces between those five points), so that the number of segments
varies; the spline is 4-3-...-3-4 (square: 4 n + 2 unknowns and conditions).

A draw is redrawn, and counted, when

- a key point is not reachable inside the joint range (``key_points``),
- the motion at every segment time on its upper bound leaves the joint range
  (``joint_range``), or
- that slowest motion exceeds a rate limit of one of the limit sets (``limits``):
  every emitted task has a feasible point under every limit set, so a solver that
  certifies nothing has failed on a solvable task.

Task ``index`` of ``seed`` depends on (seed, index, stream) only: the generator of
each task is seeded from them, never from the tasks before it, so a sweep of 100
tasks is the first 100 tasks of a sweep of 1,000.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..check.limits import KinematicLimits
from ..errors import DeltaOCPError
from ..problem import SegmentTimeProblem
from ..robot.geometry import DeltaGeometry
from .gate_path import gate_path

__all__ = [
    "GATE_LEGS",
    "MAX_REDRAWS",
    "LimitSet",
    "RandomTask",
    "RedrawCounts",
    "TaskRanges",
    "gate_degrees",
    "random_gate_task",
]

#: Segments of the plain gate path (pick, lifted pick, mid, above place, place).
GATE_LEGS = 4
#: A task that needs more redraws than this raises: the ranges miss the workspace or the
#: limits are impossible (the error says which redraws dominated).
MAX_REDRAWS = 2_000
#: Via points on a leg with k of them sit at (j + 1 + u) / (k + 1), |u| <= this: spread,
#: never coincident.
VIA_JITTER = 0.25


def _range(name: str, value, *, integer: bool = False) -> tuple:
    try:
        low, high = value
    except (TypeError, ValueError):
        raise DeltaOCPError(f"{name} must be [low, high], got {value!r}") from None
    kind = int if integer else float
    if integer and not all(
        isinstance(v, int | np.integer) and not isinstance(v, bool) for v in (low, high)
    ):
        raise DeltaOCPError(f"{name} must be two integers, got {value!r}")
    low, high = kind(low), kind(high)
    if not (np.isfinite(low) and np.isfinite(high) and low <= high):
        raise DeltaOCPError(f"{name} must be finite with low <= high, got [{low!r}, {high!r}]")
    return (low, high)


@dataclass(frozen=True)
class TaskRanges:
    """Ranges every task is drawn from (uniformly), mm; ``segments`` inclusive.

    ``xy_mm`` bounds x and y of pick and place, ``z_mm`` their z; ``lift_mm`` is added
    to z at both ends (non-zero: the paper lifts by +50 mm), ``mid_lift_mm`` raises the
    mid point above the lifted midpoint; ``segments`` = 4 + the number of via points.
    """

    xy_mm: tuple[float, float] = (-350.0, 350.0)
    z_mm: tuple[float, float] = (700.0, 850.0)
    lift_mm: tuple[float, float] = (20.0, 80.0)
    mid_lift_mm: tuple[float, float] = (0.0, 60.0)
    segments: tuple[int, int] = (GATE_LEGS, GATE_LEGS)

    def __post_init__(self) -> None:
        for name in ("xy_mm", "z_mm", "lift_mm", "mid_lift_mm"):
            object.__setattr__(self, name, _range(name, getattr(self, name)))
        low, high = self.lift_mm
        if low <= 0.0 <= high:
            raise DeltaOCPError(
                f"lift_mm must not contain 0 (a zero lift makes pick and lifted pick "
                f"coincide), got [{low:g}, {high:g}]"
            )
        segments = _range("segments", self.segments, integer=True)
        if segments[0] < GATE_LEGS:
            raise DeltaOCPError(
                f"segments must be >= {GATE_LEGS} (the gate path's legs), got {list(segments)}"
            )
        object.__setattr__(self, "segments", segments)


@dataclass(frozen=True)
class LimitSet:
    """One limit set a task must be feasible under at its slowest (upper-bound) times."""

    limits: KinematicLimits
    time_bounds_s: tuple[float, float]


@dataclass(frozen=True)
class RedrawCounts:
    """How many draws of one task were rejected, by reason."""

    key_points: int = 0
    joint_range: int = 0
    limits: int = 0

    @property
    def total(self) -> int:
        """All rejected draws."""
        return self.key_points + self.joint_range + self.limits


@dataclass(frozen=True)
class RandomTask:
    """One drawn task: key points (n + 1, 3) mm, degrees 4-3-...-3-4, its redraws."""

    seed: int
    index: int
    key_points_mm: np.ndarray
    degrees: tuple[int, ...]
    redraws: RedrawCounts

    @property
    def n_segments(self) -> int:
        """Number of segments n."""
        return len(self.degrees)

    def problem(self, limit_set: LimitSet, geometry: DeltaGeometry) -> SegmentTimeProblem:
        """Return the segment-time problem of this task under one limit set."""
        return SegmentTimeProblem(
            self.key_points_mm,
            limit_set.limits,
            time_bounds_s=limit_set.time_bounds_s,
            degrees=self.degrees,
            geometry=geometry,
        )


def gate_degrees(n_segments: int) -> tuple[int, ...]:
    """The square family 4-3-...-3-4 of ``n_segments`` >= 2 segments."""
    if n_segments < 2:
        raise DeltaOCPError(f"n_segments must be >= 2, got {n_segments}")
    return (4, *([3] * (n_segments - 2)), 4)


def _via_points(rng: np.random.Generator, corners: np.ndarray, n_via: int) -> np.ndarray:
    """Insert ``n_via`` points on the straight legs between consecutive ``corners``."""
    legs = corners.shape[0] - 1
    per_leg = np.bincount(rng.integers(legs, size=n_via), minlength=legs)
    points = [corners[0]]
    for leg, count in enumerate(per_leg):
        start, end = corners[leg], corners[leg + 1]
        jitter = rng.uniform(-VIA_JITTER, VIA_JITTER, size=count)
        fractions = (np.arange(1, count + 1) + jitter) / (count + 1)
        points.extend(start + f * (end - start) for f in fractions)
        points.append(end)
    return np.array(points)


def _draw_points(rng: np.random.Generator, ranges: TaskRanges) -> np.ndarray:
    """One draw of the key points (not yet checked), shape (n + 1, 3)."""

    def point():
        return np.array([*rng.uniform(*ranges.xy_mm, size=2), rng.uniform(*ranges.z_mm)])

    pick, place = point(), point()
    lift = rng.uniform(*ranges.lift_mm)
    rise = rng.uniform(*ranges.mid_lift_mm)
    n_segments = int(rng.integers(ranges.segments[0], ranges.segments[1] + 1))
    corners = gate_path(pick, place, lift, mid_lift_mm=rise).points_mm
    return _via_points(rng, corners, n_segments - GATE_LEGS)


def _rejection(points, degrees, geometry, limit_sets: Sequence[LimitSet]) -> str | None:
    """Why a draw is rejected ("key_points", "joint_range", "limits") or None."""
    problems = []
    for limit_set in limit_sets:
        try:
            problems.append(
                SegmentTimeProblem(
                    points,
                    limit_set.limits,
                    time_bounds_s=limit_set.time_bounds_s,
                    degrees=degrees,
                    geometry=geometry,
                )
            )
        except DeltaOCPError:  # a key point unreachable, outside the range, or coincident
            return "key_points"
    for problem in problems:
        check = problem.evaluate(problem.upper_bounds_s[None]).check
        if check.joint_range_violation[0] > 0.0:
            return "joint_range"
        if not check.feasible[0]:
            return "limits"
    return None


def random_gate_task(
    geometry: DeltaGeometry,
    ranges: TaskRanges,
    limit_sets: Sequence[LimitSet],
    *,
    seed: int,
    index: int,
    stream: int = 0,
    max_redraws: int = MAX_REDRAWS,
) -> RandomTask:
    """Return task ``index`` of ``seed`` (and ``stream``, e.g. one per geometry).

    Raises
    ------
    DeltaOCPError
        If ``max_redraws`` draws in a row are rejected; the message gives the counts by
        reason, so an empty workspace (key points) reads apart from impossible limits.
    """
    if not limit_sets:
        raise DeltaOCPError("limit_sets must hold at least one limit set, got none")
    rng = np.random.default_rng([int(seed), int(index), int(stream)])
    counts = {"key_points": 0, "joint_range": 0, "limits": 0}
    for _ in range(max_redraws + 1):
        points = _draw_points(rng, ranges)
        degrees = gate_degrees(points.shape[0] - 1)
        reason = _rejection(points, degrees, geometry, limit_sets)
        if reason is None:
            points.setflags(write=False)
            return RandomTask(seed, index, points, degrees, RedrawCounts(**counts))
        counts[reason] += 1
    detail = ", ".join(f"{k} {v}" for k, v in counts.items())
    raise DeltaOCPError(
        f"no valid task in {max_redraws + 1} draws (rejected: {detail}): the ranges miss the "
        "reachable workspace (key_points) or the limits cannot be met at the upper time "
        "bound (limits)"
    )
