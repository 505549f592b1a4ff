"""The peak SQP over the multi-start: each start's local run, the cheapest certified.

The starts are IPOPT's (:func:`delta_ocp.solvers.starts.start_rows`, same seed
streams), so for one seed both solvers start from the same time vectors. Each local
run (:mod:`.local`) returns its cheapest iterate within tolerance by its own rows; the
exact checker (``problem.evaluate``) then decides, and a run that stopped short of
feasibility is scaled exactly (``certify_by_scaling``), as IPOPT's exchange loop does.
A start the checker already passes counts as an answer too. A run its line search
stopped outside runs once more from its least violating point (``_restarts``); if that
run stops outside too, the start runs again with the elastic slack priced ten times
higher (``_repriced``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...check.scaling import certify_by_scaling
from ...problem import SegmentTimeProblem
from ..starts import start_rows
from .local import REPRICED_ELASTIC_PRICE, run_lockstep
from .reduction import PeakModel

__all__ = ["PeakSQPResult", "solve_peak_sqp"]


@dataclass(frozen=True)
class PeakSQPResult:
    """The best certified point over the starts, with per-start records.

    Attributes
    ----------
    times_s : ndarray (n,), the cheapest certified point, else the least violating
    certified : bool, the exact checker passes ``times_s`` (max_violation <= tolerance)
    violation : float, the checker's max_violation at ``times_s``
    start_s : ndarray (k, n), the starts
    runs : list of LocalRun, one per start
    outcome_total_s : ndarray (k,), each start's certified total, its restart's and
        repriced run's included (NaN if none)
    wall_time_s : float
    restarts : dict of start index -> LocalRun, the runs restarted (:func:`_restarts`)
    repriced : dict of start index -> LocalRun, the starts run again at a higher slack
        price (:func:`_repriced`)
    """

    times_s: np.ndarray
    certified: bool
    violation: float
    start_s: np.ndarray
    runs: list
    outcome_total_s: np.ndarray
    wall_time_s: float
    restarts: dict = field(default_factory=dict)
    repriced: dict = field(default_factory=dict)

    @property
    def all_runs(self) -> list:
        """The runs, then the restarts, then the repriced runs."""
        return [*self.runs, *self.restarts.values(), *self.repriced.values()]

    @property
    def iterations(self) -> int:
        return sum(run.iterations for run in self.all_runs)

    @property
    def linearisations(self) -> int:
        return sum(run.linearisations for run in self.all_runs)


def solve_peak_sqp(
    problem: SegmentTimeProblem,
    *,
    seed: int | None,
    starts=None,
    n_scaled_samples: int,
    n_rate_shapes: int,
    include_upper_start: bool,
    n_random_starts: int,
    max_iterations: int,
    tolerance: float,
) -> PeakSQPResult:
    """Run the local SQP from every start; return the cheapest point the checker passes."""
    wall_start = time.perf_counter()
    rows = start_rows(
        problem,
        starts,
        seed=seed,
        n_scaled_samples=n_scaled_samples,
        n_rate_shapes=n_rate_shapes,
        include_upper_start=include_upper_start,
        n_random_starts=n_random_starts,
        tolerance=tolerance,
    )
    model = PeakModel(problem)
    runs = run_lockstep(model, rows, tolerance=tolerance, max_iterations=max_iterations)
    restarts = _restarts(model, runs, tolerance=tolerance, max_iterations=max_iterations)
    repriced = _repriced(model, rows, restarts, tolerance=tolerance, max_iterations=max_iterations)
    owners = [*range(len(runs)), *restarts, *repriced]  # the start of each end point
    ends = np.array([run.times_s for run in [*runs, *restarts.values(), *repriced.values()]])
    # The checker's, for all runs in one call.
    end_violation = problem.evaluate(ends, unlimited_peaks=False).check.max_violation
    candidates = [
        _certified_point(problem, times, v, tolerance)
        for times, v in zip(ends, end_violation, strict=True)
    ]
    totals = np.full(len(runs), np.nan)
    for owner, (times, ok) in zip(owners, candidates, strict=True):
        if ok:
            totals[owner] = np.fmin(totals[owner], times.sum())
    clipped = np.clip(rows, *problem.time_bounds_s)
    start_violation = problem.evaluate(clipped, unlimited_peaks=False).check.max_violation
    candidates += [
        (times, True) for times, v in zip(clipped, start_violation, strict=True) if v <= tolerance
    ]
    certified = [times for times, ok in candidates if ok]
    if certified:
        best = min(certified, key=lambda t: float(t.sum()))
    else:
        best = ends[int(np.argmin(end_violation))]
    return PeakSQPResult(
        times_s=best,
        certified=bool(certified),
        violation=_violation(problem, best),
        start_s=rows,
        runs=runs,
        outcome_total_s=totals,
        wall_time_s=time.perf_counter() - wall_start,
        restarts=restarts,
        repriced=repriced,
    )


def _restarts(model: PeakModel, runs: list, *, tolerance: float, max_iterations: int) -> dict:
    """Run again, with a fresh model, every run whose line search stopped it outside.

    A run's BFGS Hessian and penalty are built along its path; where they no longer fit
    (varied task 31036: all four runs stopped so, the least violating point 1.4e-6
    outside), a new run from that point (identity Hessian, penalty 1) converged to the
    optimum in 8 iterations. Returns {start index: the new run}. Its end is one more
    candidate: the first run's end stays one, so no answer gets worse.
    """
    stalled = [i for i, run in enumerate(runs) if _stopped_outside(run, tolerance)]
    if not stalled:
        return {}
    points = np.array([runs[i].times_s for i in stalled])
    again = run_lockstep(model, points, tolerance=tolerance, max_iterations=max_iterations)
    return dict(zip(stalled, again, strict=True))


def _repriced(model: PeakModel, starts, restarts: dict, *, tolerance, max_iterations) -> dict:
    """Run again from its start every start whose restart stopped outside too, with the
    elastic slack at ``REPRICED_ELASTIC_PRICE``.

    An exact penalty below the multipliers makes an infeasible point the merit's
    minimum, and a restart from there stays in its valley (varied tasks 32586 and 32808:
    every run and restart stopped 2.2e-3 to 1e-2 outside). From the starts, at the
    higher price, both certify the optimum. Returns {start index: the new run}; its end
    is one more candidate.
    """
    stalled = [i for i, run in restarts.items() if _stopped_outside(run, tolerance)]
    if not stalled:
        return {}
    again = run_lockstep(
        model,
        np.asarray(starts, dtype=float)[stalled],
        tolerance=tolerance,
        max_iterations=max_iterations,
        elastic_price=REPRICED_ELASTIC_PRICE,
    )
    return dict(zip(stalled, again, strict=True))


def _stopped_outside(run, tolerance: float) -> bool:
    """The run's line search stopped it outside the limits."""
    return run.reason == "line search" and run.violation > tolerance


def _violation(problem: SegmentTimeProblem, times: np.ndarray) -> float:
    return float(problem.evaluate(times[None, :]).check.max_violation[0])


def _certified_point(problem, times, violation: float, tolerance: float):
    """(times, certified): a run's end as the checker judged it, scaled exactly if outside."""
    if violation <= tolerance:
        return times, True
    scaled, _, certified = certify_by_scaling(problem, times, tolerance=tolerance)
    return scaled, certified
