"""Ruckig (community edition) rest-to-rest motions, as a registry entry.

``mode = "stop_at_each"``: one time-synchronised, time-optimal rest-to-rest Ruckig motion
from each joint key point to the next, so the robot stops at every key point and passes
each exactly. ``mode = "pick_to_place"``: one motion from the first key point straight
to the last in joint space; it **ignores the path** (the intermediate key points are not
passed), so its ``key_point_breaks`` is None and the certificate checks only the ends:
a reference row, not a solution of the task.

Limits: the problem's velocity, acceleration and jerk limits. Without a jerk limit the
jerk is infinite, which Ruckig's community edition supports as its second-order
(acceleration-limited, bang-coast-bang) mode. Ruckig needs an acceleration limit; a
problem without one is planned with ``max_acceleration_if_unlimited_rad_s2`` (stated in
``info``), or the solve fails with a one-line message if that is unset.

Conversion: every phase of every joint is a cubic in local time
p + v tau + a tau^2 / 2 + j tau^3 / 6 (Ruckig's profile arrays); the pieces of the
:class:`PiecewisePolynomial` are the union of the joints' phase boundaries (boundaries
closer than ``MERGE_TOLERANCE_S`` are one), each joint re-expanded about the piece start.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass

import numpy as np

from ..problem import SegmentTimeProblem
from ..result import RawSolution
from ..trajectory.piecewise import PiecewisePolynomial
from ._peers import check_choice
from .options import check_real
from .registry import SolverSpec

__all__ = ["MERGE_TOLERANCE_S", "SPEC", "RuckigOptions", "ruckig_pieces"]

#: Phase boundaries of different joints closer than this are one breakpoint, s.
MERGE_TOLERANCE_S = 1e-12


@dataclass(frozen=True)
class RuckigOptions:
    """Options of the Ruckig plan.

    Attributes
    ----------
    mode : str, "stop_at_each" (rest at every key point) or "pick_to_place" (ignores the path)
    max_acceleration_if_unlimited_rad_s2 : float or None, used only if the problem has no
        acceleration limit (Ruckig needs one)
    """

    mode: str = "stop_at_each"
    max_acceleration_if_unlimited_rad_s2: float | None = None

    def __post_init__(self) -> None:
        check_choice("mode", self.mode, ("stop_at_each", "pick_to_place"))
        if self.max_acceleration_if_unlimited_rad_s2 is not None:
            object.__setattr__(
                self,
                "max_acceleration_if_unlimited_rad_s2",
                check_real(
                    "max_acceleration_if_unlimited_rad_s2",
                    self.max_acceleration_if_unlimited_rad_s2,
                    minimum=1e-9,
                ),
            )


def _phase_state(profile, start_s: float, end_s: float) -> np.ndarray:
    """Local cubic coefficients (4,) of one joint on the piece [start_s, end_s].

    The phase is the one holding the piece's midpoint: a merged breakpoint may lie a
    rounding error before this joint's own phase boundary, and the piece must follow
    the phase it spans, expanded about its start.
    """
    ends = np.cumsum(profile.t)
    k = int(np.searchsorted(ends, 0.5 * (start_s + end_s), side="right"))
    if k >= len(profile.t):  # after its last phase (it has finished): at rest at pf
        return np.array([profile.p[-1], profile.v[-1], profile.a[-1] / 2.0, 0.0])
    p, v, a, j = profile.p[k], profile.v[k], profile.a[k], profile.j[k]
    d = start_s - (ends[k] - profile.t[k])
    return np.array(
        [p + v * d + a * d**2 / 2 + j * d**3 / 6, v + a * d + j * d**2 / 2, (a + j * d) / 2, j / 6]
    )


def ruckig_pieces(trajectory) -> tuple[np.ndarray, list[np.ndarray]]:
    """Return (breakpoints (P + 1,) from 0, local coefficients [(4, J)] * P) of a Ruckig motion."""
    profiles = list(trajectory.profiles[0])  # one section: no intermediate waypoints
    for profile in profiles:
        if profile.brake.duration > 0.0:
            raise ValueError("ruckig profile starts with a brake phase: start is not at rest")
    bounds = np.concatenate([[0.0], *(np.cumsum(p.t) for p in profiles), [trajectory.duration]])
    bounds = np.sort(bounds[(bounds >= 0.0) & (bounds <= trajectory.duration)])
    merged = [bounds[0]]
    for b in bounds[1:]:
        if b - merged[-1] > MERGE_TOLERANCE_S:
            merged.append(b)
    merged[-1] = trajectory.duration
    breaks = np.array(merged)
    pieces = [
        np.stack([_phase_state(p, start, end) for p in profiles], axis=1)
        for start, end in itertools.pairwise(breaks)
    ]
    return breaks, pieces


def _limits(problem: SegmentTimeProblem, options: RuckigOptions) -> tuple[np.ndarray, ...]:
    limits = problem.limits
    acceleration = limits.max_acceleration_rad_s2
    if acceleration is None:
        if options.max_acceleration_if_unlimited_rad_s2 is None:
            raise ValueError(
                "ruckig needs an acceleration limit and the problem has none: set "
                "ruckig.max_acceleration_if_unlimited_rad_s2"
            )
        acceleration = np.full(limits.n_joints, options.max_acceleration_if_unlimited_rad_s2)
    jerk = limits.max_jerk_rad_s3
    jerk = np.full(limits.n_joints, np.inf) if jerk is None else jerk
    return limits.max_velocity_rad_s, acceleration, jerk


def rest_to_rest(start_rad, target_rad, velocity, acceleration, jerk):
    """Return Ruckig's time-optimal synchronised rest-to-rest ``Trajectory``."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    dofs = len(start_rad)
    parameters = InputParameter(dofs)
    parameters.current_position = [float(v) for v in start_rad]
    parameters.target_position = [float(v) for v in target_rad]
    parameters.max_velocity = [float(v) for v in velocity]
    parameters.max_acceleration = [float(v) for v in acceleration]
    parameters.max_jerk = [float(v) for v in jerk]
    trajectory = Trajectory(dofs)
    result = Ruckig(dofs).calculate(parameters, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig failed: {result}")
    return trajectory


def solve(problem: SegmentTimeProblem, options: RuckigOptions, seed: int) -> RawSolution:
    """Plan the rest-to-rest Ruckig motions and join them (``seed`` unused: deterministic)."""
    knots = problem.knots_rad
    stops = knots if options.mode == "stop_at_each" else knots[[0, -1]]
    velocity, acceleration, jerk = _limits(problem, options)
    breaks, pieces, key_breaks, durations = [0.0], [], [0], []
    for start, target in itertools.pairwise(stops):
        segment = rest_to_rest(start, target, velocity, acceleration, jerk)
        local_breaks, local_pieces = ruckig_pieces(segment)
        breaks.extend(breaks[-1] + local_breaks[1:])
        pieces.extend(local_pieces)
        key_breaks.append(len(breaks) - 1)
        durations.append(segment.duration)
    trajectory = PiecewisePolynomial.from_local(
        breaks, pieces, tuple(key_breaks) if options.mode == "stop_at_each" else None
    )
    info = {
        "options": asdict(options),
        "segment_durations_s": durations,
        "acceleration_used_rad_s2": float(np.max(acceleration)),
        "jerk_used_rad_s3": float(np.max(jerk)),
        "ignores_path": options.mode == "pick_to_place",
    }
    message = (
        "ignores the path: pick to place directly"
        if options.mode == "pick_to_place"
        else ("rest at every key point")
    )
    return RawSolution(
        trajectory=trajectory,
        x=np.array(durations),
        nit=len(durations),
        nfev=len(durations),
        message=message,
        info=info,
    )


SPEC = SolverSpec(
    name="ruckig",
    label="Ruckig, rest at each key point",
    options_type=RuckigOptions,
    solve=solve,
    requires=("ruckig",),
    extra="peers",
)
