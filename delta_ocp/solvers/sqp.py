"""The peak SQP (:mod:`.peak_sqp`) as a registry entry: the fast certified solver.

It solves the same problem as ``ipopt`` from the same starts, in the segment times
alone: no CasADi build, no slot layers, no exchange rounds. Each iteration takes the
exact peaks of the current motion as constraint rows (their gradients from the
spline's linear system), so its iterates converge to a point the exact checker
passes as it is. ``benchmarks/bench_sqp.py`` compares it with IPOPT side by side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..check.certificate import FEASIBILITY_TOLERANCE
from ..problem import SegmentTimeProblem
from ..result import RawSolution
from .options import check_int
from .registry import SolverSpec
from .segment_probes import solve_with_probes
from .starts import DEFAULT_SCALED_SAMPLES, FALLBACK_RANDOM_STARTS, validate_start_policy

__all__ = ["SPEC", "SQPOptions"]

#: Cap on the iterations per start (the start options' caps are ``START_INTEGER_RANGES``).
MAX_ITERATIONS_RANGE = (1, 10_000)


@dataclass(frozen=True)
class SQPOptions:
    """Options of the peak SQP; the start policy is IPOPT's (same names, same defaults).

    Attributes
    ----------
    starts : tuple of tuples, optional, extra initial time vectors (clipped into the bounds)
    n_scaled_samples : int, random shapes scaled exactly onto the limits; the cheapest
        certified one is the first start (0: none)
    n_rate_shapes : int, shapes from the knots' rises, scaled the same way (0: none)
    n_random_starts : int, starts uniform in the box from the run's seed
    include_upper_start : bool, also start from every t_k at its upper bound
    n_fallback_starts : int, uniform random starts added when no point of the others
        passes the checker (:func:`.starts.fallback_start_rows`; 0: none)
    max_iterations : int, SQP iterations per start
    segment_probes : bool, then start again from the certified answer with each t_k in
        turn on its lower bound, keeping the lower answer (:mod:`.segment_probes`; n more
        local runs)
    """

    starts: tuple[tuple[float, ...], ...] | None = None
    n_scaled_samples: int = DEFAULT_SCALED_SAMPLES
    n_rate_shapes: int = 0
    n_random_starts: int = 3
    include_upper_start: bool = True
    n_fallback_starts: int = FALLBACK_RANDOM_STARTS
    max_iterations: int = 200
    segment_probes: bool = False

    def __post_init__(self) -> None:
        low, high = MAX_ITERATIONS_RANGE
        checked = check_int("max_iterations", self.max_iterations, minimum=low, maximum=high)
        object.__setattr__(self, "max_iterations", checked)
        validate_start_policy(self)


def solve(problem: SegmentTimeProblem, options: SQPOptions, seed: int) -> RawSolution:
    """Run the multi-start peak SQP and return its raw answer."""
    if options.segment_probes:
        return solve_with_probes(problem, "sqp", options, seed)
    from .peak_sqp.solve import solve_peak_sqp

    result = solve_peak_sqp(
        problem,
        seed=seed,
        starts=options.starts,
        n_scaled_samples=options.n_scaled_samples,
        n_rate_shapes=options.n_rate_shapes,
        include_upper_start=options.include_upper_start,
        n_random_starts=options.n_random_starts,
        n_fallback_starts=options.n_fallback_starts,
        max_iterations=options.max_iterations,
        tolerance=FEASIBILITY_TOLERANCE,
    )
    verdict = "certified" if result.certified else "not certified"
    message = (
        f"{verdict} by the exact checker ({int(np.sum(np.isfinite(result.outcome_total_s)))} "
        f"of {len(result.runs)} starts certified); stops: "
        + ", ".join(sorted({run.reason for run in result.runs}))
        + (f"; {len(result.restarts)} restarted" if result.restarts else "")
        + (f", {len(result.repriced)} repriced" if result.repriced else "")
        + (f", {len(result.restored)} restored" if result.restored else "")
        + (f"; {result.fallback_starts} random starts added" if result.fallback_starts else "")
    )
    info = {
        "n_starts": len(result.runs),
        "iterations": [run.iterations for run in result.runs],
        "linearisations": [run.linearisations for run in result.runs],
        "stop_reasons": [run.reason for run in result.runs],
        "restarts": {int(i): run.reason for i, run in result.restarts.items()},
        "repriced": {int(i): run.reason for i, run in result.repriced.items()},
        "restored": {int(i): run.reason for i, run in result.restored.items()},
        "fallback_starts": result.fallback_starts,
    }
    history = {"start_s": result.start_s, "outcome_total_s": result.outcome_total_s}
    return RawSolution.from_segment_times(
        problem,
        result.times_s,
        nit=result.iterations,
        nfev=result.linearisations,
        message=message,
        history=history,
        info=info,
    )


SPEC = SolverSpec(
    name="sqp",
    label="SQP on exact peaks",
    options_type=SQPOptions,
    solve=solve,
)
