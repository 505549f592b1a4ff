"""IPOPT over more than the segment times: free coefficients, a free via point, clearance.

A registry entry for :mod:`.segment_nlp.extended_solve`. ``degrees`` picks a family
(default: the task's); with free coefficients (4-4-4-4, 4-5-5-4, 5-5-5-5) they are
decision variables beside the times. ``via_box_mm`` frees the mid key point inside
that box of offsets from its configured position, ``lift_range_mm`` the two lift
points along the lift direction; their joint values follow by the symbolic IK inside
the NLP. A task's clearance plane is imposed by the symbolic FK (``impose_clearance``).

The answer passes the key points where the NLP put them: the certificate checks the
motion against the numeric IK of those points (``RawSolution.key_points_mm``), and
``info`` records the offsets and the dense clearance margin.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import DeltaOCPError
from ..problem import SegmentTimeProblem
from ..result import RawSolution
from ..trajectory.family import spline_family
from .options import OptionsError, check_bool, check_int
from .registry import SolverSpec

__all__ = ["SPEC", "IPOPTFreeOptions"]


@dataclass(frozen=True)
class IPOPTFreeOptions:
    """Options of the extended segment-time NLP.

    Attributes
    ----------
    degrees : tuple of int or None, the family (None: the task's)
    via_box_mm : ((dx, dy, dz) low, (dx, dy, dz) high) or None, offsets of the mid point
    lift_range_mm : (low, high) or None, offsets of both lift points along the lift
    impose_clearance : bool, impose the task's clearance plane (if it has one)
    n_random_starts, include_upper_start : starts with the problem's free-coefficient rule
    include_square_start : bool, start from the certified optimum of the task's own
        (square) family, embedded; it is a certified candidate itself
    max_rounds : int, exchange rounds per start (also the slot layers built)
    n_grid_intervals : int, fixed grid per segment
    n_clearance_points : int, clearance rows per covered segment (uniform in s)
    """

    degrees: tuple[int, ...] | None = None
    via_box_mm: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    lift_range_mm: tuple[float, float] | None = None
    impose_clearance: bool = True
    n_random_starts: int = 2
    include_upper_start: bool = True
    include_square_start: bool = True
    max_rounds: int = 12
    n_grid_intervals: int = 7
    n_clearance_points: int = 24

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.degrees is not None:
            try:
                set_(self, "degrees", spline_family(tuple(self.degrees)).degrees)
            except (DeltaOCPError, TypeError) as exc:
                raise OptionsError(f"degrees: {exc}") from None
        set_(self, "via_box_mm", _box(self.via_box_mm))
        set_(self, "lift_range_mm", _interval(self.lift_range_mm))
        for name in ("impose_clearance", "include_upper_start", "include_square_start"):
            set_(self, name, check_bool(name, getattr(self, name)))
        for name, low, high in (
            ("n_random_starts", 0, 100),
            ("max_rounds", 1, 60),
            ("n_grid_intervals", 1, 100),
            ("n_clearance_points", 1, 200),
        ):
            set_(self, name, check_int(name, getattr(self, name), minimum=low, maximum=high))


def _box(value):
    if value is None:
        return None
    try:
        low, high = (np.asarray(v, dtype=float) for v in value)
    except (TypeError, ValueError):
        raise OptionsError(
            f"via_box_mm must be [[dx, dy, dz], [dx, dy, dz]], got {value!r}"
        ) from None
    if (
        low.shape != (3,)
        or high.shape != (3,)
        or not np.all(np.isfinite(low) & (low <= 0) & (high >= 0))
    ):
        raise OptionsError(
            "via_box_mm must be [low, high] of 3 finite offsets with low <= 0 <= high, "
            f"got {value!r}"
        )
    return (tuple(low.tolist()), tuple(high.tolist()))


def _interval(value):
    if value is None:
        return None
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise OptionsError(f"lift_range_mm must be [low, high], got {value!r}") from None
    if not (np.isfinite(low) and np.isfinite(high) and low <= 0.0 <= high):
        raise OptionsError(f"lift_range_mm must be finite with low <= 0 <= high, got {value!r}")
    return (low, high)


def solve(problem: SegmentTimeProblem, options: IPOPTFreeOptions, seed: int) -> RawSolution:
    """Run the extended NLP and return its raw answer (the motion, the moved key points)."""
    from .segment_nlp.extended_solve import ExtendedSettings, clearance_margin_mm, solve_extended

    degrees = options.degrees or problem.degrees
    if len(degrees) != problem.n_segments:
        raise DeltaOCPError(
            f"degrees {'-'.join(map(str, degrees))} need {len(degrees) + 1} key points, "
            f"the task has {problem.n_segments + 1}"
        )
    # The options are the settings' fields but the seed; the task's family when unset.
    fields = {f.name: getattr(options, f.name) for f in dataclasses.fields(options)}
    settings = ExtendedSettings(**(fields | {"degrees": degrees, "seed": seed}))
    answer = solve_extended(problem, settings)
    info = {
        "degrees": "-".join(map(str, degrees)),
        "key_points_mm": answer.key_points_mm,
        "via_offset_mm": answer.via_offset_mm.tolist(),
        "lift_offsets_mm": answer.lift_offsets_mm.tolist(),
        "clearance_margin_mm": clearance_margin_mm(problem, answer),
        "start": answer.start,
        "scale": answer.scale,
        "rounds": answer.rounds,
        "build_time_s": answer.build_time_s,
        "n_variables": answer.n_variables,
        "n_constraints": answer.n_constraints,
    }
    history = {
        # a motion of its own (its coefficients are not a function of the times alone)
        "motion_breakpoints_s": answer.trajectory.breakpoints_s,
        "motion_coefficients": answer.trajectory.coefficients,
        "key_points_mm": answer.key_points_mm,
    }
    message = (
        f"{'certified' if answer.certified else 'not certified'}, family {info['degrees']}, "
        f"best start {answer.start}, lambda - 1 = {answer.scale - 1.0:.3g}"
    )
    return RawSolution(
        trajectory=answer.trajectory,
        x=answer.times_s,
        segment_times_s=answer.times_s,
        nit=answer.iterations,
        nfev=answer.rounds,
        message=message,
        history=history,
        info=info,
        # A point the numeric IK rejects (outside the reach or the joint range) cannot be
        # certified against: judge the motion against the task's own key points instead.
        key_points_mm=answer.key_points_mm if np.isfinite(answer.violation) else None,
    )


SPEC = SolverSpec(
    name="ipopt_free",
    label="IPOPT, free coefficients / via point",
    options_type=IPOPTFreeOptions,
    solve=solve,
)
