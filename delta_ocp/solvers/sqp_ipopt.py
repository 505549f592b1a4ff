"""Both certified segment-time solvers on one task, the lower certified answer kept.

The SQP on exact peaks (``sqp``) and IPOPT (``ipopt``) each end in a local optimum
above the reference now and then (varied never-miss run: IPOPT 7 and the SQP 24 of
15,000 tasks, and one SQP miss more among its CPU-tied tasks judged on another CPU), but
both on only two tasks of that run (37392 and 43089, where every start of both ends in
the same local optimum): from the same starts their paths mostly lead into different
basins.
This solver runs both, each exactly as its own registry
entry does (same start policy, same seed), and keeps the cheaper certified answer, so
it is never worse than either. IPOPT is not also started from the SQP's answer: that
would spare IPOPT's fallback to its old starts whenever the SQP certifies, and so lose
this guarantee.

Unlike ``sqp`` alone, it runs the SQP with its segment probes by default
(``sqp_probes``; :mod:`.segment_probes`: the solver again from its certified answer with
each t_k in turn on its lower bound, a probe's answer kept only if certified lower),
since it is the entry chosen for reach: with them the SQP reaches the reference on
37392 and 43089 too, so no task of the varied run is missed by this solver, and probes
only ever lower an answer, so no task it reached before is lost. The SQP's probes, not
IPOPT's: both fix those two, and the SQP's cost a few SQP runs (1.11x the time on the
paper's cases), IPOPT's about half as much again (1.68x with both; the README, "Which to
use when").
``segment_probes = true`` probes with both; ``sqp_probes = false`` runs the two solves
alone, about 1.1-1.3x IPOPT's time (``bench_sqp.py --both``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ..problem import SegmentTimeProblem
from ..result import OptimizationResult, RawSolution, SolverStatus
from .options import check_bool
from .registry import SolverSpec
from .registry import solve as certified_solve
from .starts import DEFAULT_SCALED_SAMPLES, FALLBACK_RANDOM_STARTS, validate_start_policy

__all__ = ["SPEC", "SQPThenIPOPTOptions"]


@dataclass(frozen=True)
class SQPThenIPOPTOptions:
    """The start policy both solvers share (``ipopt``'s names and defaults).

    Attributes
    ----------
    starts : tuple of tuples, optional, extra initial time vectors (clipped into the bounds)
    n_scaled_samples : int, random shapes scaled exactly onto the limits (0: none)
    n_rate_shapes : int, shapes from the knots' rises, scaled the same way (0: none)
    n_random_starts : int, starts uniform in the box from the run's seed
    include_upper_start : bool, also start from every t_k at its upper bound
    n_fallback_starts : int, uniform random starts each solver adds when its own starts
        give no answer it trusts (0: none)
    segment_probes : bool, each solver then starts again from its certified answer with
        each t_k in turn on its lower bound (:mod:`.segment_probes`)
    sqp_probes : bool, the SQP's segment probes even where ``segment_probes`` is false
        (on here, off in the ``sqp`` entry: a few SQP runs, and they reach the two varied
        never-miss tasks both solvers miss)
    """

    starts: tuple[tuple[float, ...], ...] | None = None
    n_scaled_samples: int = DEFAULT_SCALED_SAMPLES
    n_rate_shapes: int = 0
    n_random_starts: int = 3
    include_upper_start: bool = True
    n_fallback_starts: int = FALLBACK_RANDOM_STARTS
    segment_probes: bool = False
    sqp_probes: bool = True

    def __post_init__(self) -> None:
        validate_start_policy(self)
        object.__setattr__(self, "sqp_probes", check_bool("sqp_probes", self.sqp_probes))


def _chosen(sqp: OptimizationResult, ipopt: OptimizationResult) -> tuple[str, OptimizationResult]:
    """The cheaper certified answer (IPOPT on a tie), else IPOPT's (its verdict decides)."""
    if sqp.success and not (ipopt.success and ipopt.fun <= sqp.fun):
        return "sqp", sqp
    return "ipopt", ipopt


def solve(problem: SegmentTimeProblem, options: SQPThenIPOPTOptions, seed: int) -> RawSolution:
    """Run the SQP, then IPOPT, from the same starts; return the lower certified answer."""
    policy = asdict(options)  # exactly the start policy of sqp and ipopt ...
    sqp_probes = policy.pop("sqp_probes") or policy["segment_probes"]  # ... and the SQP's probes
    sqp = certified_solve(
        problem, "sqp", seed=seed, options={**policy, "segment_probes": sqp_probes}
    )
    ipopt = certified_solve(problem, "ipopt", seed=seed, options=policy)
    name, best = _chosen(sqp, ipopt)
    verdicts = {"sqp": sqp, "ipopt": ipopt}
    message = f"{name}'s answer kept; " + "; ".join(
        f"{key}: {result.status.value}, {result.fun:.9g} s"
        + ("" if result.success else f" ({result.message})")
        for key, result in verdicts.items()
    )
    info = {
        "chosen": name,
        **{f"{key}_total_s": float(result.fun) for key, result in verdicts.items()},
        **{f"{key}_wall_time_s": result.wall_time_s for key, result in verdicts.items()},
        **{
            f"{key}_probes_kept": result.info["segment_probes"]["kept"]
            for key, result in verdicts.items()
            if "segment_probes" in result.info
        },
    }
    if best.status is SolverStatus.SOLVER_ERROR:  # neither gave a motion to certify
        return RawSolution.failure(message, info=info)
    return RawSolution.from_segment_times(
        problem,
        best.x,
        nit=sqp.nit + ipopt.nit,
        nfev=sqp.nfev + ipopt.nfev,
        message=message,
        info=info,
        infeasibility_proven=ipopt.status is SolverStatus.INFEASIBLE and not sqp.success,
    )


SPEC = SolverSpec(
    name="sqp_ipopt",
    label="SQP and IPOPT, the lower kept",
    options_type=SQPThenIPOPTOptions,
    solve=solve,
)
