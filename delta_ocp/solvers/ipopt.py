"""IPOPT on the segment-time NLP with exact constraints, as a registry entry.

The CasADi NLP (:mod:`delta_ocp.solvers.segment_nlp`) is imported only when a
solve runs, so validating a config or importing the registry stays cheap.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..problem import SegmentTimeProblem
from ..result import RawSolution, SolverStatus
from .options import check_bool, check_int
from .registry import SolverSpec
from .segment_probes import solve_with_probes
from .starts import (
    DEFAULT_SCALED_SAMPLES,
    FALLBACK_RANDOM_STARTS,
    START_INTEGER_RANGES,
    validate_start_policy,
)

__all__ = ["SPEC", "IPOPTOptions"]


#: Caps on the integer options (shared with ``solve_ipopt``'s own validation), so that a
#: typo cannot build an NLP that never finishes.
INTEGER_RANGES = {
    "max_rounds": (1, 200),
    **START_INTEGER_RANGES,
    "n_grid_intervals": (1, 200),
    "n_slot_layers": (1, 100),
}


@dataclass(frozen=True)
class IPOPTOptions:
    """Options of the certified IPOPT solve (:func:`.segment_nlp.solve.solve_ipopt`).

    Attributes
    ----------
    starts : tuple of tuples, optional, extra initial time vectors (e.g. a PSO result),
        clipped into the bounds
    n_scaled_samples : int, random shapes of the time vector (from the run's seed), each
        scaled exactly onto the rate limits; the cheapest certified one is the first
        start (0: none). When no start certifies, the old 1 + 3 starts on the
        first-order exchange run too (they alone make an INFEASIBLE verdict).
    n_rate_shapes : int, shapes from the knots' rises over the rate limits (and jittered
        copies), scaled the same way; the cheapest is a second near start (0: none, the
        default; the sweeps' cheap policy uses 256 without upper or random starts)
    n_random_starts : int, starts drawn uniformly in the box from the run's seed
    include_upper_start : bool, also start from every t_k at its upper bound
    n_fallback_starts : int, uniform random starts added when no run that IPOPT solved
        ended certified and the task is not shown infeasible
        (:func:`.starts.fallback_start_rows`; 0: none)
    max_rounds : int, cap on exchange rounds (IPOPT solves) per start; the exchange
        otherwise refines until the certificate's tolerance is met
    n_grid_intervals : int, fixed grid s = i / n_grid_intervals per segment
    n_slot_layers : int, rounds of critical points kept as constraints
    slot_correction : bool, slot rows follow the peak by a Newton step (fewer rounds)
    segment_probes : bool, then start again from the certified answer with each t_k in
        turn on its lower bound, keeping the lower answer (:mod:`.segment_probes`; n more
        local runs)

    The acceptance tolerance is the certificate's ``FEASIBILITY_TOLERANCE``, not an option.
    """

    starts: tuple[tuple[float, ...], ...] | None = None
    n_scaled_samples: int = DEFAULT_SCALED_SAMPLES
    n_rate_shapes: int = 0
    n_random_starts: int = 3
    include_upper_start: bool = True
    n_fallback_starts: int = FALLBACK_RANDOM_STARTS
    max_rounds: int = 30
    n_grid_intervals: int = 7
    n_slot_layers: int = 30
    slot_correction: bool = True
    segment_probes: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name, (low, high) in INTEGER_RANGES.items():
            if name not in START_INTEGER_RANGES:
                set_(self, name, check_int(name, getattr(self, name), minimum=low, maximum=high))
        set_(self, "slot_correction", check_bool("slot_correction", self.slot_correction))
        validate_start_policy(self)


def solve(problem: SegmentTimeProblem, options: IPOPTOptions, seed: int) -> RawSolution:
    """Run the multi-start certified IPOPT solve and return its raw answer."""
    if options.segment_probes:
        return solve_with_probes(problem, "ipopt", options, seed)
    from .segment_nlp.solve import solve_ipopt  # builds CasADi solvers on first use

    policy = {key: value for key, value in asdict(options).items() if key != "segment_probes"}
    result = solve_ipopt(problem, seed=seed, **policy)
    times = np.asarray(result.x, dtype=float)
    solved = np.all(np.isfinite(times)) and np.all(times > 0.0)
    if result.status is SolverStatus.SOLVER_ERROR or not solved:
        return RawSolution.failure(result.message, history=result.history, info=result.info)
    return RawSolution.from_segment_times(
        problem,
        times,
        nit=result.nit,
        nfev=result.nfev,
        message=result.message,
        history=result.history,
        info=result.info,
        # INFEASIBLE from solve_ipopt means IPOPT reported every start's finite-point
        # relaxation infeasible, and a relaxation's infeasibility carries over to the
        # continuous problem (IPOPT's test is local: hence all starts must agree).
        infeasibility_proven=result.status is SolverStatus.INFEASIBLE,
    )


SPEC = SolverSpec(
    name="ipopt",
    label="IPOPT, exact constraints",
    options_type=IPOPTOptions,
    solve=solve,
)
