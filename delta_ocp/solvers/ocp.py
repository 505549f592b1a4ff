"""Time-optimal control through the key points: what no polynomial family can beat.

For a :class:`~delta_ocp.problem.SegmentTimeProblem` this solves the minimum-time
problem of the joint motion through the same joint key points (``problem.knots_rad``)
in order, at rest at both ends (q' = 0 **and** q'' = 0, as the rest-to-rest splines
are, so the comparison is fair), under the same velocity, acceleration and (when
given) jerk limits and the joint range. One phase per segment with its own free
duration (the segment-time box ``time_bounds_s`` is the splines' search space, not a
property of the task, so it does not bound the phases), N equal intervals per phase,
constant jerk per interval integrated exactly: the answer is a piecewise cubic and
every limit is imposed in continuous time (:mod:`.optimal_control.transcription`).
Without a jerk limit the jerk is free (continuous piecewise-linear acceleration).

The registry certifies the motion like every other answer. A certified transcription
is a feasible motion, so its time is an upper bound of the true optimum, and it
tightens as N grows; :func:`delta_ocp.check.lower_bound.per_joint_lower_bound` gives a
proven lower bound.

Built with CasADi ``Opti`` rather than rockit: the phases, the exact per-interval
velocity certificate (a Lukacs cone per interval, with its own multiplier variable)
and the Bernstein range margin are a few matrix lines in Opti, which is what rockit
builds on; rockit's stages impose path constraints at grid points (not in continuous
time) and would be one more dependency for no gain here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..check.lower_bound import bang_coast_bang_time, per_joint_lower_bound
from ..check.peaks import exact_peaks
from ..check.scaling import scaling_factor
from ..problem import SegmentTimeProblem
from ..result import RawSolution
from ..trajectory.piecewise import PiecewisePolynomial
from .options import OptionsError, check_bool, check_int, check_real
from .registry import SolverSpec

__all__ = ["SPEC", "OCPOptions", "OptimalMotion", "optimal_motion"]

#: Initial guesses: the certified IPOPT 4-3-3-4 optimum, or the 4-3-3-4 spline at
#: per-segment bang-bang times slowed (exactly) until it meets the rate limits.
INITIAL_GUESSES = ("spline", "ipopt")


@dataclass(frozen=True)
class OCPOptions:
    """Options of the time-optimal control solve.

    Attributes
    ----------
    n_intervals : int, equal intervals per phase (constant jerk on each)
    initial_guess : str, "spline" (the 4-3-3-4 spline at per-segment bang-bang times,
        slowed exactly until it meets the rate limits; no solve) or "ipopt" (the
        certified IPOPT 4-3-3-4 optimum, falling back to "spline" if it fails)
    tol : float, IPOPT's ``tol``
    max_iter : int, IPOPT's ``max_iter``
    impose_clearance : bool, impose the task's clearance plane (if any) at every node of
        the phases it covers, by the symbolic forward kinematics
    """

    n_intervals: int = 20
    initial_guess: str = "spline"
    tol: float = 1e-10
    max_iter: int = 1000
    impose_clearance: bool = True

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        intervals = check_int("n_intervals", self.n_intervals, minimum=2, maximum=400)
        set_(self, "n_intervals", intervals)
        if self.initial_guess not in INITIAL_GUESSES:
            raise OptionsError(
                f"initial_guess must be one of {', '.join(INITIAL_GUESSES)}, "
                f"got {self.initial_guess!r}"
            )
        set_(self, "tol", check_real("tol", self.tol, minimum=1e-14, maximum=1e-2))
        set_(self, "max_iter", check_int("max_iter", self.max_iter, minimum=1, maximum=100000))
        set_(self, "impose_clearance", check_bool("impose_clearance", self.impose_clearance))

    def ipopt_options(self) -> dict:
        """The nlpsol options of this solve."""
        from .optimal_control.transcription import IPOPT_DEFAULTS

        return {**IPOPT_DEFAULTS, "ipopt.tol": self.tol, "ipopt.max_iter": self.max_iter}


@dataclass(frozen=True)
class _Units:
    """Scaled units: time T0, velocity V0, position V0 T0, acceleration V0 / T0."""

    time_s: float
    velocity_rad_s: float

    @property
    def position_rad(self) -> float:
        return self.velocity_rad_s * self.time_s

    @property
    def acceleration_rad_s2(self) -> float:
        return self.velocity_rad_s / self.time_s

    @property
    def jerk_rad_s3(self) -> float:
        return self.velocity_rad_s / self.time_s**2


def _units(knots_rad, limits) -> _Units:
    """Pick T0 so the phase durations are O(1): the lower bound per segment."""
    bound = per_joint_lower_bound(knots_rad, limits).bound_s
    n_segments = knots_rad.shape[0] - 1
    time_s = bound / n_segments if bound > 0.0 else 0.1
    return _Units(time_s, float(np.max(limits.max_velocity_rad_s)))


def _scaled_parameters(knots_rad, limits, joint_limits_rad, units: _Units) -> dict:
    parameters = {
        "knots": knots_rad.T / units.position_rad,
        "v_max": limits.max_velocity_rad_s / units.velocity_rad_s,
        "q_range": np.asarray(joint_limits_rad, dtype=float) / units.position_rad,
    }
    if limits.max_acceleration_rad_s2 is not None:
        parameters["a_max"] = limits.max_acceleration_rad_s2 / units.acceleration_rad_s2
    if limits.max_jerk_rad_s3 is not None:
        parameters["j_max"] = limits.max_jerk_rad_s3 / units.jerk_rad_s3
    return parameters


def _bang_bang_times(knots_rad, limits) -> np.ndarray:
    """Per segment, the slowest joint's bang-(coast)-bang time over its step (a guess)."""
    v_max = float(np.min(limits.max_velocity_rad_s))
    a_max = limits.max_acceleration_rad_s2
    a_max = None if a_max is None else float(np.min(a_max))
    steps = np.max(np.abs(np.diff(knots_rad, axis=0)), axis=1)
    return np.array([max(bang_coast_bang_time(d, v_max, a_max), 1e-3) for d in steps])


def _slowed(trajectory, limits):
    """The exact uniform slow-down that makes a motion meet its rate limits (s factor)."""
    peaks = exact_peaks(trajectory.coefficients[None], trajectory.durations_s[None]).squeeze()
    ratios = [
        float(np.max(peaks.by_order(r) / limits.by_order(r)))
        if limits.by_order(r) is not None
        else float("nan")
        for r in (1, 2, 3)
    ]
    return scaling_factor(*ratios)


def _quintic_guess(knots_rad, limits) -> tuple[PiecewisePolynomial, np.ndarray]:
    """Rest-to-rest quintics per segment at bang-bang times, slowed to meet the rates."""
    times = _bang_bang_times(knots_rad, limits)
    steps = np.diff(knots_rad, axis=0)
    pieces = []
    for step, start, h in zip(steps, knots_rad[:-1], times, strict=True):
        shape = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0]) / h ** np.arange(6)
        piece = shape[:, None] * step[None, :]
        piece[0] = start
        pieces.append(piece)
    breaks = np.concatenate([[0.0], np.cumsum(times)])
    motion = PiecewisePolynomial.from_local(breaks, pieces)
    scale = _slowed(motion, limits)
    return motion.retimed(scale), times * scale


def _spline_guess(problem: SegmentTimeProblem) -> tuple[object, np.ndarray]:
    """The 4-3-3-4 spline at per-segment bang-bang times, slowed until the rates are met."""
    times = _bang_bang_times(problem.knots_rad, problem.limits)
    scale = _slowed(problem.spline(times), problem.limits)
    return problem.spline(times * scale), times * scale


def _ipopt_guess(problem: SegmentTimeProblem) -> tuple[object, np.ndarray] | None:
    from .registry import solve

    result = solve(problem, "ipopt")
    if not result.success:
        return None
    return result.trajectory, np.asarray(result.x, dtype=float)


def _guess(trajectory, segment_times_s, n_intervals: int, units: _Units) -> dict:
    """Node states of a guess motion at the OCP's nodes (scaled), and matching multipliers."""
    starts = np.concatenate([[0.0], np.cumsum(segment_times_s)[:-1]])
    fractions = np.arange(n_intervals) / n_intervals
    nodes = (starts[:, None] + fractions[None, :] * segment_times_s[:, None]).ravel()
    nodes = np.append(nodes, trajectory.duration_s)
    q = trajectory.position(nodes).T / units.position_rad
    v = trajectory.velocity(nodes).T / units.velocity_rad_s
    a = trajectory.acceleration(nodes).T / units.acceleration_rad_s2
    durations = np.asarray(segment_times_s) / units.time_s
    h = np.repeat(durations / n_intervals, n_intervals)[None, :]
    linear, quadratic = h * a[:, :-1], h * (a[:, 1:] - a[:, :-1]) / 2
    return {
        "durations": durations,
        "q": q,
        "v": v,
        "a": a,
        "lam_upper": np.maximum.reduce([np.zeros_like(linear), quadratic, -linear]),
        "lam_lower": np.maximum.reduce([np.zeros_like(linear), -quadratic, linear]),
    }


def _trajectory(knots_rad, solution, n_intervals: int, units: _Units):
    """The exact piecewise cubic of the node states, in physical units (rad, s)."""
    durations_s = solution.phase_durations * units.time_s
    h = np.repeat(durations_s / n_intervals, n_intervals)  # (M,)
    q = solution.position.T * units.position_rad  # (M + 1, J)
    q[::n_intervals] = knots_rad  # the equality holds to rounding: make it exact
    v = solution.velocity.T * units.velocity_rad_s
    a = solution.acceleration.T * units.acceleration_rad_s2
    jerk = (a[1:] - a[:-1]) / h[:, None]
    local = np.stack([q[:-1], v[:-1], a[:-1] / 2, jerk / 6], axis=1)  # (M, 4, J)
    breaks = np.concatenate([[0.0], np.cumsum(h)])
    key_breaks = tuple(range(0, h.size + 1, n_intervals))
    trajectory = PiecewisePolynomial.from_local(breaks, list(local), key_point_breaks=key_breaks)
    return trajectory, durations_s, _continuity_defect(local, h, q, v)


def _continuity_defect(local, h, q, v) -> float:
    """Largest |q| (rad) or |q'| (rad/s) jump at an interior breakpoint."""
    powers = h[:, None] ** np.arange(4)[None, :]  # (M, 4)
    end_q = np.einsum("mdj,md->mj", local, powers)
    end_v = np.einsum("mdj,md->mj", local[:, 1:] * np.arange(1, 4)[None, :, None], powers[:, :3])
    return float(max(np.max(np.abs(end_q - q[1:])), np.max(np.abs(end_v - v[1:]))))


@dataclass(frozen=True)
class OptimalMotion:
    """The certified-by-construction answer of :func:`optimal_motion` (rad, s).

    Attributes
    ----------
    trajectory : PiecewisePolynomial (piecewise cubic, key points at the phase boundaries)
    phase_durations_s : ndarray (n,)
    info : dict, IPOPT status, iterations, times, slow-down factor, continuity defect
    """

    trajectory: PiecewisePolynomial
    phase_durations_s: np.ndarray
    info: dict


def optimal_motion(
    knots_rad, limits, joint_limits_rad, options: OCPOptions, start=None, clearance=None
) -> OptimalMotion | None:
    """Solve the time-optimal control problem through ``knots_rad`` (K, J) in order.

    ``start`` is an initial guess (motion, segment times (K - 1,)) with the knots at its
    segment ends; None uses rest-to-rest quintics per segment. Returns None when IPOPT
    produced no finite answer. ``limits`` is a KinematicLimits for J joints.
    ``clearance`` is None or (ClearancePlane, DeltaGeometry): the plane imposed at the
    nodes of the phases it covers.
    """
    from .optimal_control.transcription import cached_transcription

    knots = np.asarray(knots_rad, dtype=float)
    units = _units(knots, limits)
    if start is None:
        start = _quintic_guess(knots, limits)
    guess = _guess(*start, options.n_intervals, units)
    scaled = _scaled_parameters(knots, limits, joint_limits_rad, units)
    shape = (knots.shape[0] - 1, options.n_intervals, limits.active_orders, knots.shape[1])
    ipopt = tuple(sorted(options.ipopt_options().items()))
    extra = ()
    if clearance is not None:
        plane, geometry = clearance
        extra = (tuple(plane.segments(knots.shape[0] - 1)), geometry)
        scaled["clearance_point_mm"] = np.asarray(plane.point_mm)
        scaled["clearance_normal"] = np.asarray(plane.normal)
        scaled["position_unit_rad"] = units.position_rad
    low, high = (float(v) for v in joint_limits_rad)
    solve_time_s, build_time_s, iterations = 0.0, 0.0, 0
    # The relaxation without the joint-range rows first; the rows only if it needs them.
    for joint_range in (False, True):
        transcription = cached_transcription(*shape, joint_range, ipopt, *extra)
        solution = transcription.solve(scaled, guess)
        solve_time_s += solution.solve_time_s
        build_time_s += transcription.build_time_s
        iterations += solution.iterations
        if not np.all(np.isfinite(solution.phase_durations)):
            return None
        trajectory, durations_s, defect = _trajectory(knots, solution, options.n_intervals, units)
        angle_low, angle_high = trajectory.angle_range()
        if np.all(angle_low >= low) and np.all(angle_high <= high):
            break
    # IPOPT meets the inequalities to its tolerance; the exact time scaling removes any
    # residual rate excess (key points and rest are unchanged by a uniform slow-down).
    scale = _slowed(trajectory, limits)
    if scale > 1.0:
        trajectory, durations_s = trajectory.retimed(scale), durations_s * scale
    info = {
        "return_status": solution.return_status,
        "ipopt_success": solution.success,
        "n_intervals": options.n_intervals,
        "scale_minus_one": scale - 1.0,
        "continuity_defect": defect,
        "joint_range_rows": joint_range,
        "iterations": iterations,
        "solve_time_s": solve_time_s,
        "build_time_s": build_time_s,
    }
    return OptimalMotion(trajectory, durations_s, info)


def solve(problem: SegmentTimeProblem, options: OCPOptions, seed: int) -> RawSolution:
    """Solve the multi-phase time-optimal control problem and return its raw answer."""
    del seed  # deterministic: the guess does not depend on it
    guess_source = options.initial_guess
    start = _ipopt_guess(problem) if guess_source == "ipopt" else None
    if start is None:
        guess_source = "spline"
        start = _spline_guess(problem)
    clearance = None
    if options.impose_clearance and problem.clearance is not None:
        clearance = (problem.clearance, problem.geometry)
    motion = optimal_motion(
        problem.knots_rad,
        problem.limits,
        problem.geometry.joint_limits_rad,
        options,
        start,
        clearance,
    )
    if motion is None:
        return RawSolution.failure("IPOPT produced no finite answer")
    info = {**motion.info, "initial_guess": guess_source, "guess_time_s": float(np.sum(start[1]))}
    return RawSolution(
        trajectory=motion.trajectory,
        x=motion.phase_durations_s,
        nit=motion.info["iterations"],
        message=f"IPOPT: {motion.info['return_status']}",
        info=info,
    )


SPEC = SolverSpec(
    name="ocp",
    label="time-optimal control (piecewise-constant jerk)",
    options_type=OCPOptions,
    solve=solve,
)
