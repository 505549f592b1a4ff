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
from ..check.scaling import scaling_factor
from ..problem import SegmentTimeProblem
from ..result import RawSolution
from ..trajectory.piecewise import PiecewisePolynomial
from .options import OptionsError, check_int, check_real
from .registry import SolverSpec

__all__ = ["SPEC", "OCPOptions"]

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
    """

    n_intervals: int = 20
    initial_guess: str = "spline"
    tol: float = 1e-10
    max_iter: int = 1000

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


def _units(problem: SegmentTimeProblem) -> _Units:
    """Pick T0 so the phase durations are O(1): the lower bound per segment."""
    bound = per_joint_lower_bound(problem.knots_rad, problem.limits).bound_s
    time_s = bound / problem.n_segments if bound > 0.0 else problem.time_bounds_s[1]
    return _Units(time_s, float(np.max(problem.limits.max_velocity_rad_s)))


def _scaled_parameters(problem: SegmentTimeProblem, units: _Units) -> dict:
    limits = problem.limits
    parameters = {
        "knots": problem.knots_rad.T / units.position_rad,
        "v_max": limits.max_velocity_rad_s / units.velocity_rad_s,
        "q_range": np.asarray(problem.geometry.joint_limits_rad) / units.position_rad,
    }
    if limits.max_acceleration_rad_s2 is not None:
        parameters["a_max"] = limits.max_acceleration_rad_s2 / units.acceleration_rad_s2
    if limits.max_jerk_rad_s3 is not None:
        parameters["j_max"] = limits.max_jerk_rad_s3 / units.jerk_rad_s3
    return parameters


def _spline_guess(problem: SegmentTimeProblem) -> tuple[object, np.ndarray]:
    """The 4-3-3-4 spline at per-segment bang-bang times, slowed until the rates are met."""
    limits = problem.limits
    v_max = float(np.min(limits.max_velocity_rad_s))
    a_max = limits.max_acceleration_rad_s2
    a_max = None if a_max is None else float(np.min(a_max))
    steps = np.max(np.abs(np.diff(problem.knots_rad, axis=0)), axis=1)
    times = np.array([max(bang_coast_bang_time(d, v_max, a_max), 1e-3) for d in steps])
    certificate = problem.certify(problem.spline(times))
    scale = scaling_factor(
        certificate.velocity_ratio, certificate.acceleration_ratio, certificate.jerk_ratio
    )
    times = times * scale
    return problem.spline(times), times


def _ipopt_guess(problem: SegmentTimeProblem) -> tuple[object, np.ndarray] | None:
    from .registry import solve

    result = solve(problem, "ipopt")
    if not result.success:
        return None
    return result.trajectory, np.asarray(result.x, dtype=float)


def _guess(trajectory, segment_times_s, n_intervals: int, units: _Units) -> dict:
    """Node states of a guess motion at the OCP's nodes (scaled), and feasible-ish multipliers."""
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


def _trajectory(problem, solution, n_intervals: int, units: _Units):
    """The exact piecewise cubic of the node states, in physical units (rad, s)."""
    durations_s = solution.phase_durations * units.time_s
    h = np.repeat(durations_s / n_intervals, n_intervals)  # (M,)
    q = solution.position.T * units.position_rad  # (M + 1, J)
    q[::n_intervals] = problem.knots_rad  # the equality holds to rounding: make it exact
    v = solution.velocity.T * units.velocity_rad_s
    a = solution.acceleration.T * units.acceleration_rad_s2
    jerk = (a[1:] - a[:-1]) / h[:, None]
    local = np.stack([q[:-1], v[:-1], a[:-1] / 2, jerk / 6], axis=1)  # (M, 4, J)
    breaks = np.concatenate([[0.0], np.cumsum(h)])
    key_breaks = tuple(range(0, h.size + 1, n_intervals))
    trajectory = PiecewisePolynomial.from_local(breaks, list(local), key_point_breaks=key_breaks)
    return trajectory, durations_s, _continuity_defect(local, h, q, v)


def _continuity_defect(local, h, q, v) -> float:
    """Largest |q| or |q'| jump at an interior breakpoint (rad, rad/s times 1 s)."""
    powers = h[:, None] ** np.arange(4)[None, :]  # (M, 4)
    end_q = np.einsum("mdj,md->mj", local, powers)
    end_v = np.einsum("mdj,md->mj", local[:, 1:] * np.arange(1, 4)[None, :, None], powers[:, :3])
    return float(max(np.max(np.abs(end_q - q[1:])), np.max(np.abs(end_v - v[1:]))))


def solve(problem: SegmentTimeProblem, options: OCPOptions, seed: int) -> RawSolution:
    """Solve the multi-phase time-optimal control problem and return its raw answer."""
    from .optimal_control.transcription import cached_transcription

    del seed  # deterministic: the guess does not depend on it
    units = _units(problem)
    shape = (problem.n_segments, options.n_intervals, problem.limits.active_orders)
    transcription = cached_transcription(*shape, problem.knots_rad.shape[1])
    guess_source = options.initial_guess
    start = _ipopt_guess(problem) if guess_source == "ipopt" else None
    if start is None:
        guess_source = "spline"
        start = _spline_guess(problem)
    guess = _guess(*start, options.n_intervals, units)
    solution = transcription.solve(
        _scaled_parameters(problem, units), guess, options.ipopt_options()
    )
    if not np.all(np.isfinite(solution.phase_durations)):
        return RawSolution.failure(f"IPOPT: {solution.return_status}")
    trajectory, durations_s, defect = _trajectory(problem, solution, options.n_intervals, units)
    certificate = problem.certify(trajectory)
    # IPOPT meets the inequalities to its tolerance; the exact time scaling removes any
    # residual rate excess (key points and rest are unchanged by a uniform slow-down).
    scale = scaling_factor(
        certificate.velocity_ratio, certificate.acceleration_ratio, certificate.jerk_ratio
    )
    if scale > 1.0:
        trajectory, durations_s = trajectory.retimed(scale), durations_s * scale
    return RawSolution(
        trajectory=trajectory,
        x=durations_s,
        nit=solution.iterations,
        message=f"IPOPT: {solution.return_status}",
        info={
            "return_status": solution.return_status,
            "ipopt_success": solution.success,
            "n_intervals": options.n_intervals,
            "initial_guess": guess_source,
            "guess_time_s": float(np.sum(start[1])),
            "scale_minus_one": scale - 1.0,
            "continuity_defect": defect,
            "solve_time_s": solution.solve_time_s,
            "build_time_s": transcription.build_time_s,
        },
    )


SPEC = SolverSpec(
    name="ocp",
    label="time-optimal control (piecewise-constant jerk)",
    options_type=OCPOptions,
    solve=solve,
)
