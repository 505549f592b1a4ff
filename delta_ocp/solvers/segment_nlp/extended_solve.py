"""The exchange loop of the extended NLP (:mod:`.extended`): free coefficients, key points.

Each start solves the NLP with slots at the critical points of the current iterate,
judges the solution with the one certificate (its own coefficients, not a rule's, and
the knots of the key points where it moved them, by the *numeric* IK), adds the new
critical points as a layer and re-solves warm-started, until certified or the round
cap; a point slightly over a rate limit is then slowed exactly (every time times
lambda: the normalised coefficients of a uniformly stretched spline still meet every
condition, whatever the family).

Starts: the certified optimum of the task's own square family (e.g. the plain
4-3-3-4 IPOPT solve), embedded in the richer family (a cubic is a quartic with a zero
leading coefficient) with the key points unmoved, which is itself a certified member
of the larger search space, so the answer is never slower than it; then the
upper-bound times and random times with the free coefficients of the problem's rule.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..._logging import get_logger
from ...analysis.cartesian import cartesian_metrics
from ...check.certificate import FEASIBILITY_TOLERANCE, certify
from ...check.scaling import scaling_factor
from ...errors import DeltaOCPError
from ...problem import SegmentTimeProblem
from ...robot.kinematics import forward_kinematics
from ...trajectory.family import spline_family
from ...trajectory.piecewise import PiecewisePolynomial
from .extended import ExtendedNLP, ExtendedShape, cached_extended_nlp

__all__ = ["ExtendedAnswer", "ExtendedSettings", "solve_extended"]

logger = get_logger(__name__)

_SOLVED = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})

#: A start stops once an iterate is certified by a uniform stretch lambda <= this.
SCALE_ACCEPT = 1.0 + 1e-6


@dataclass(frozen=True)
class ExtendedSettings:
    """What to free and how hard to search, with the run's seed.

    Every field is required: the defaults and their validation live in one place,
    :class:`~delta_ocp.solvers.ipopt_free.IPOPTFreeOptions`, whose fields these are.
    """

    degrees: tuple[int, ...]
    via_box_mm: tuple[tuple[float, ...], tuple[float, ...]] | None
    lift_range_mm: tuple[float, float] | None
    impose_clearance: bool
    n_random_starts: int
    include_upper_start: bool
    include_square_start: bool
    max_rounds: int
    n_grid_intervals: int
    n_clearance_points: int
    seed: int


@dataclass(frozen=True)
class ExtendedAnswer:
    """The best point found: its motion and where it put the key points."""

    trajectory: PiecewisePolynomial
    times_s: np.ndarray
    key_points_mm: np.ndarray
    certified: bool
    violation: float
    scale: float
    start: str
    rounds: int
    iterations: int
    build_time_s: float
    wall_time_s: float
    n_variables: int
    n_constraints: int
    via_offset_mm: np.ndarray
    lift_offsets_mm: np.ndarray

    @property
    def total_s(self) -> float:
        return float(np.sum(self.times_s))

    def better_than(self, other: ExtendedAnswer | None) -> bool:
        if other is None or self.certified != other.certified:
            return other is None or self.certified
        if self.certified:
            return self.total_s < other.total_s
        return self.violation < other.violation


def lift_direction(key_points_mm) -> np.ndarray:
    """Unit vector from the pick point to the first lift point."""
    lift = np.asarray(key_points_mm[1], float) - np.asarray(key_points_mm[0], float)
    return lift / np.linalg.norm(lift)


def _shape(problem: SegmentTimeProblem, settings: ExtendedSettings) -> ExtendedShape:
    n = len(settings.degrees)
    via = None
    if settings.via_box_mm is not None:
        if n % 2:
            raise DeltaOCPError(
                f"via_box_mm needs a mid key point (an even number of segments), got {n}"
            )
        via = n // 2
    lifts = (1, n - 1) if settings.lift_range_mm is not None else ()
    clearance = ()
    if settings.impose_clearance and problem.clearance is not None:
        clearance = tuple(problem.clearance.segments(n))
    return ExtendedShape(
        degrees=settings.degrees,
        active_orders=problem.limits.active_orders,
        geometry=problem.geometry,
        n_grid_intervals=settings.n_grid_intervals,
        n_slot_layers=settings.max_rounds,
        via_point=via,
        lift_points=lifts,
        clearance_segments=clearance,
        n_clearance_points=settings.n_clearance_points,
        n_joints=int(problem.knots_rad.shape[1]),
    )


def _offset_bounds(nlp: ExtendedNLP, settings: ExtendedSettings):
    low, high = [], []
    if nlp.shape.via_point is not None:
        low.extend(settings.via_box_mm[0])
        high.extend(settings.via_box_mm[1])
    for _ in nlp.shape.lift_points:
        low.append(settings.lift_range_mm[0])
        high.append(settings.lift_range_mm[1])
    return np.array(low, float), np.array(high, float)


def _moved_key_points(problem, nlp: ExtendedNLP, via, lifts) -> np.ndarray:
    points = np.array(problem.key_points_mm, dtype=float)
    if nlp.shape.via_point is not None:
        points[nlp.shape.via_point] += via
    direction = lift_direction(problem.key_points_mm)
    for i, h in zip(nlp.shape.lift_points, lifts, strict=True):
        points[i] += h * direction
    return points


def _task(problem, degrees, key_points) -> SegmentTimeProblem:
    """The problem whose knots the motion must pass: numeric IK of the (moved) key points."""
    return dataclasses.replace(problem, key_points_mm=key_points, degrees=degrees)


@dataclass(frozen=True)
class _Judged:
    """The exact verdict of one decision vector (and its dense clearance check)."""

    trajectory: PiecewisePolynomial
    times_s: np.ndarray
    key_points_mm: np.ndarray
    certified: bool
    violation: float
    scale: float = 1.0
    clearance_mm: float = float("inf")
    clearance_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    @property
    def acceptable(self) -> bool:
        """Certified and (where a plane is imposed) clear of it densely."""
        return self.certified and self.clearance_mm >= -CLEARANCE_TOLERANCE_MM

    def key(self) -> tuple:
        """Acceptable first (lowest time), then the least violation, then clearance deficit."""
        if self.acceptable:
            return (0, float(np.sum(self.times_s)), 0.0)
        return (1, max(self.violation, 0.0), -min(self.clearance_mm, 0.0))


def _judge(problem, nlp, x, tolerance) -> _Judged:
    """Certify the motion of a decision vector (scaled if slightly over a rate limit)."""
    times, stacked, via, lifts = nlp.unpack(x)
    times = np.clip(times, *problem.time_bounds_s)
    points = _moved_key_points(problem, nlp, via, lifts)
    breaks = np.concatenate([[0.0], np.cumsum(times)])
    padded = nlp.padded(stacked)
    trajectory = PiecewisePolynomial(breaks, padded, tuple(range(times.size + 1)))
    clearance_mm, clearance_s = _closest_approach(problem, nlp, padded)  # the path: unscaled
    record = {"clearance_mm": clearance_mm, "clearance_s": clearance_s}
    try:
        task = _task(problem, nlp.shape.degrees, points)
    except DeltaOCPError:  # a moved point outside the reach or the joint range
        return _Judged(trajectory, times, points, False, np.inf, **record)
    certificate = certify(task, trajectory, times)
    violation = max(certificate.max_violation, certificate.task_violation)
    if violation <= tolerance:
        return _Judged(trajectory, times, points, True, violation, **record)
    scale = scaling_factor(
        certificate.velocity_ratio, certificate.acceleration_ratio, certificate.jerk_ratio
    )
    if certificate.task_violation <= tolerance and np.isfinite(scale) and scale > 1.0:
        scaled = trajectory.retimed(scale)
        if certify(task, scaled, times * scale).feasible:
            return _Judged(scaled, times * scale, points, True, violation, scale, **record)
    return _Judged(trajectory, times, points, False, violation, **record)


#: Clearance accepted as met: the dense margin may fall this far below 0 (mm).
CLEARANCE_TOLERANCE_MM = 1e-6

#: Points per segment of the solver's own dense clearance check (uniform in s).
CLEARANCE_CHECK_POINTS = 1001


def _closest_approach(problem, nlp: ExtendedNLP, padded) -> tuple[float, np.ndarray]:
    """(least signed distance mm, the s of each covered segment's closest approach)."""
    segments = nlp.shape.clearance_segments
    if not segments:
        return float("inf"), np.zeros(0)
    s = np.linspace(0.0, 1.0, CLEARANCE_CHECK_POINTS)
    powers = s[:, None] ** np.arange(padded.shape[1])[None, :]
    margins, where = [], []
    for k in segments:
        angles = powers @ padded[k]  # (S, J)
        try:
            distance = problem.clearance.signed_distance_mm(
                forward_kinematics(angles, problem.geometry)
            )
        except DeltaOCPError:  # a pose FK cannot close: no clearance to speak of
            return float("-inf"), np.full(len(segments), 0.5)
        margins.append(float(distance.min()))
        where.append(float(s[int(np.argmin(distance))]))
    return min(margins), np.array(where)


def _rule_stacked(problem, degrees, times) -> np.ndarray:
    """Stacked coefficients (N, J) of the problem's rule member at these times."""
    family = spline_family(degrees)
    rule = dataclasses.replace(problem, degrees=degrees)
    padded = family.coefficients(
        times[None], problem.knots_rad, rule.free_coefficients(times[None])
    )
    return np.concatenate([padded[0, k, : d + 1] for k, d in enumerate(degrees)], axis=0)


def _embedded_stacked(spline_coefficients, base_degrees, degrees) -> np.ndarray | None:
    """The square family's coefficients as a member of ``degrees`` (None: not contained)."""
    if len(base_degrees) != len(degrees) or any(
        b > d for b, d in zip(base_degrees, degrees, strict=True)
    ):
        return None
    blocks = []
    for k, (b, d) in enumerate(zip(base_degrees, degrees, strict=True)):
        block = np.zeros((d + 1, spline_coefficients.shape[2]))
        block[: b + 1] = spline_coefficients[k, : b + 1]
        blocks.append(block)
    return np.concatenate(blocks, axis=0)


def _square_start(problem, degrees, seed):
    """(times, stacked) of the certified optimum of the problem's own square family."""
    if problem.family.n_free:
        return None
    from .solve import solve_ipopt

    result = solve_ipopt(problem, seed=seed)
    if not result.success:
        return None
    times = np.asarray(result.x, dtype=float)
    stacked = _embedded_stacked(problem.spline(times).coefficients, problem.degrees, degrees)
    return None if stacked is None else (times, stacked)


def _starts(problem, nlp: ExtendedNLP, settings: ExtendedSettings):
    starts = []
    if settings.include_square_start:
        square = _square_start(problem, settings.degrees, settings.seed)
        if square is not None:
            starts.append(("square_family_optimum", nlp.pack_x(*square), True))
    lower, upper = problem.time_bounds_s
    rows = []
    if settings.include_upper_start:
        rows.append(("upper_bounds", np.full(problem.n_segments, upper)))
    rng = np.random.default_rng(settings.seed)
    for i in range(settings.n_random_starts):
        rows.append((f"random_{i}", rng.uniform(lower, upper, problem.n_segments)))
    for name, times in rows:
        starts.append(
            (name, nlp.pack_x(times, _rule_stacked(problem, settings.degrees, times)), False)
        )
    return starts


def _parameters(problem, nlp: ExtendedNLP, layers, clearance_layers):
    clearance = None
    if nlp.shape.clearance_segments:
        clearance = (problem.clearance.point_mm, problem.clearance.normal)
    return nlp.pack_parameters(
        problem.knots_rad,
        problem.key_points_mm,
        lift_direction(problem.key_points_mm),
        clearance,
        layers,
        clearance_layers,
    )


def _run_start(problem, nlp, settings, name, x0, is_certified_start, tolerance):
    """The exchange loop from one start; returns (best answer fields, rounds, iterations)."""
    lbx_t, ubx_t = problem.lower_bounds_s, problem.upper_bounds_s
    free = np.full(nlp.n_unknowns * nlp.shape.n_joints, np.inf)
    low_o, high_o = _offset_bounds(nlp, settings)
    bounds = {
        "lbx": np.concatenate([lbx_t, -free, low_o]),
        "ubx": np.concatenate([ubx_t, free, high_o]),
    }
    best = _judge(problem, nlp, x0, tolerance) if is_certified_start else None
    x_best = x0 if is_certified_start else None
    start_judged = best or _judge(problem, nlp, x0, tolerance)
    layers = [nlp.slot_values(nlp.padded(nlp.unpack(x0)[1]))]
    clearance_layers = [start_judged.clearance_s]
    warm, rounds, iterations, x = {}, 0, 0, x0
    for _ in range(settings.max_rounds):
        lbg, ubg = nlp.constraint_bounds(
            problem.limits, problem.geometry.joint_limits_rad, len(layers)
        )
        solver = nlp.warm_solver if warm else nlp.solver
        parameters = _parameters(problem, nlp, layers, clearance_layers)
        try:
            solution = solver(x0=x, p=parameters, lbg=lbg, ubg=ubg, **bounds, **warm)
        except RuntimeError as exc:
            logger.warning("extended NLP start %s failed: %s", name, exc)
            break
        stats = solver.stats()
        rounds += 1
        iterations += int(stats.get("iter_count", 0))
        x = np.asarray(solution["x"], dtype=float).ravel()
        if not np.all(np.isfinite(x)):
            break
        judged = _judge(problem, nlp, x, tolerance)
        if best is None or judged.key() < best.key():
            best, x_best = judged, x
        status = str(stats.get("return_status", ""))
        # Stop when acceptable as it is, or by a stretch costing at most SCALE_ACCEPT - 1
        # of the time (the rounds to refine further cost seconds for < 1e-6 relative).
        done = judged.acceptable and judged.scale <= SCALE_ACCEPT
        if done or status not in _SOLVED:
            break
        layers = [*layers, nlp.slot_values(nlp.padded(nlp.unpack(x)[1]))]
        clearance_layers = [*clearance_layers, judged.clearance_s]
        lam_g = np.asarray(solution["lam_g"], dtype=float).ravel()
        warm = {"lam_x0": np.asarray(solution["lam_x"], dtype=float).ravel(), "lam_g0": lam_g}
    return (None if best is None else (x_best, best)), rounds, iterations


def solve_extended(problem: SegmentTimeProblem, settings: ExtendedSettings) -> ExtendedAnswer:
    """Return the best answer over every start (certified beats uncertified)."""
    wall = time.perf_counter()
    shape = _shape(problem, settings)
    misses = cached_extended_nlp.cache_info().misses
    nlp = cached_extended_nlp(shape)
    build_time = nlp.build_time_s if cached_extended_nlp.cache_info().misses > misses else 0.0
    best, best_start, total_rounds, total_iterations = None, "", 0, 0
    for name, x0, certified_start in _starts(problem, nlp, settings):
        found, rounds, iterations = _run_start(
            problem, nlp, settings, name, x0, certified_start, FEASIBILITY_TOLERANCE
        )
        total_rounds += rounds
        total_iterations += iterations
        if found is not None and (best is None or found[1].key() < best[1].key()):
            best, best_start = found, name
    if best is None:
        raise RuntimeError("every start of the extended NLP failed")
    x, judged = best
    _, _, via, lifts = nlp.unpack(x)
    return ExtendedAnswer(
        trajectory=judged.trajectory,
        times_s=judged.times_s,
        key_points_mm=judged.key_points_mm,
        certified=judged.certified,
        violation=float(judged.violation),
        scale=float(judged.scale),
        start=best_start,
        rounds=total_rounds,
        iterations=total_iterations,
        build_time_s=build_time,
        wall_time_s=time.perf_counter() - wall,
        n_variables=int(x.size),
        n_constraints=nlp.n_constraints,
        via_offset_mm=via,
        lift_offsets_mm=lifts,
    )


def clearance_margin_mm(problem, answer: ExtendedAnswer) -> float:
    """The dense clearance margin of an answer (NaN without a clearance plane)."""
    metrics = cartesian_metrics(
        answer.trajectory, answer.key_points_mm, problem.geometry, problem.clearance
    )
    return metrics.clearance_margin_mm
