"""Segment probes: a certified solver started again from its answer, one segment at a time
on its lower bound.

The local optima that IPOPT and the SQP end in on the varied never-miss run's known
misses differ from the reference's optimum mostly in one or two segments: the better
optimum makes a segment short, often onto its (raised) lower time bound, a basin that
none of the default starts enters (IPOPT's barrier keeps its iterates off the bounds).
A probe starts the same solver from its certified answer with t_k set to its lower bound,
for every k off it in turn (one more local run each, no other start); the lower
certified answer of the two phases is kept, so the answer is never worse than without
probes, and where no probe certifies lower it is the same vector to the bit. Off by
default in ``ipopt`` and ``sqp`` for its cost: 1.40-1.75x (IPOPT) and 1.47-1.78x (SQP)
the time on the paper's four cases (two passes, both beside other work), 1.54x and 1.12x
on the default run's twelve varied tasks, and
2.4-5x IPOPT's on a long known-miss task (``benchmarks/bench_known_miss_starts.py``);
``sqp_ipopt``, the entry chosen for reach, runs its SQP with them (:mod:`.sqp_ipopt`).
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from ..problem import SegmentTimeProblem
from ..result import OptimizationResult, RawSolution, SolverStatus

__all__ = ["AT_BOUND", "PROBE_GAIN", "PROBE_ONLY", "probe_starts", "solve_with_probes"]

#: A probe's answer replaces the first only when lower by more than this, relatively: the
#: same optimum reached again differs by rounding (or by the certificate's 1e-9 slack),
#: a distinct local optimum by far more (0.05 % to 31 % on the known misses).
PROBE_GAIN = 1e-9

#: A t_k within this of its lower bound, relatively, is on it (solvers end within ~1e-10).
AT_BOUND = 1e-6

#: The start policy of the probe phase: the probes alone (``starts``), no other start.
PROBE_ONLY = {
    "n_scaled_samples": 0,
    "n_rate_shapes": 0,
    "n_random_starts": 0,
    "include_upper_start": False,
    "n_fallback_starts": 0,
    "segment_probes": False,
}


def probe_starts(problem: SegmentTimeProblem, times_s) -> np.ndarray:
    """(m, n) starts: ``times_s`` with t_k on its lower bound, one row per k whose t_k is
    above it by more than ``AT_BOUND`` (a t_k on it would start from the answer itself)."""
    times = np.asarray(times_s, dtype=float)
    lower = np.broadcast_to(np.asarray(problem.time_bounds_s[0], dtype=float), times.shape)
    probed = np.flatnonzero(times > lower * (1.0 + AT_BOUND))
    rows = np.tile(times, (probed.size, 1))
    rows[np.arange(probed.size), probed] = lower[probed]
    return rows


def solve_with_probes(
    problem: SegmentTimeProblem, solver: str, options, seed: int | None
) -> RawSolution:
    """Run registry entry ``solver`` with ``options`` (probes off), then its probes from a
    certified answer; return the lower certified answer as a raw solution."""
    from .registry import solve as certified_solve  # the registry imports the solvers

    policy = {**asdict(options), "segment_probes": False}
    first = certified_solve(problem, solver, seed=seed, options=policy)
    if not first.success:
        return _as_raw(problem, first, first, f"{first.message}; no probes (not certified)")
    rows = probe_starts(problem, first.x)
    if rows.shape[0] == 0:
        message = f"{first.message}; no probes (every t_k on its lower bound)"
        return _as_raw(problem, first, first, message)
    probes = {**policy, **PROBE_ONLY, "starts": tuple(map(tuple, rows.tolist()))}
    second = certified_solve(problem, solver, seed=seed, options=probes)
    lower = second.success and second.fun < first.fun * (1.0 - PROBE_GAIN)
    best = second if lower else first
    message = f"{first.message}; segment probes: {rows.shape[0]} starts, " + (
        f"{second.fun:.9g} s kept (was {first.fun:.9g} s)" if lower else "none lower"
    )
    return _as_raw(problem, best, first, message, extra=second, n_probes=rows.shape[0])


def _as_raw(
    problem,
    best: OptimizationResult,
    first: OptimizationResult,
    message: str,
    extra: OptimizationResult | None = None,
    n_probes: int = 0,
) -> RawSolution:
    """``best``'s times as a raw solution (the registry certifies them again), with the
    iterations of both phases, the first phase's infeasibility verdict and, in ``info``,
    what the probes did (``n_probes`` 0: none ran, the first phase's answer kept)."""
    phases = [first] if extra is None else [first, extra]
    nit = sum(int(result.nit) for result in phases)
    nfev = sum(int(result.nfev) for result in phases)
    probed = extra is not None and extra.success
    info = {
        "first_info": dict(first.info),
        "segment_probes": {
            "n_probes": int(n_probes),
            "first_total_s": float(first.fun),
            "probe_total_s": float(extra.fun) if probed else float("nan"),
            "kept": "probe" if best is extra else "first",
        },
    }
    if best.status is SolverStatus.SOLVER_ERROR or not np.all(np.isfinite(best.x)):
        return RawSolution.failure(message, info=info)
    return RawSolution.from_segment_times(
        problem,
        best.x,
        nit=nit,
        nfev=nfev,
        message=message,
        history=dict(best.history),
        info=info,
        infeasibility_proven=first.status is SolverStatus.INFEASIBLE,
    )
