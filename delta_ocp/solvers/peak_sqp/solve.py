"""The peak SQP over the multi-start: each start's local run, the cheapest certified.

The starts are IPOPT's (:func:`delta_ocp.solvers.starts.start_rows`, same seed
streams), so for one seed both solvers start from the same time vectors. Each local
run (:mod:`.local`) returns its cheapest iterate within tolerance by its own rows; the
exact checker (``problem.evaluate``) then decides, and a run that stopped short of
feasibility is scaled exactly (``certify_by_scaling``), as IPOPT's exchange loop does.
A start the checker already passes counts as an answer too. A run its line search
stopped outside runs once more from its least violating point (``_restarts``); if that
run stops outside too, the start runs again with the elastic slack priced ten times
higher (``_repriced``). If no point of any start passes the checker, each start's least
violating end is brought inside by :mod:`.restoration` and run once more from there
(``_restored``). If still none passes, ``n_fallback_starts`` more random starts
(:func:`..starts.fallback_start_rows`) run, with restarts (``_attempt``). Both are
fallbacks, so every answer that certifies without them is unchanged.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ...check.scaling import certify_by_scaling
from ...problem import SegmentTimeProblem
from ..starts import FALLBACK_RANDOM_STARTS, fallback_start_rows, start_rows
from .local import REPRICED_ELASTIC_PRICE, run_lockstep
from .reduction import PeakModel
from .restoration import restore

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
    restored : dict of start index -> LocalRun, the runs from the restored points when no
        other point certified (:func:`_restored`)
    fallback_starts : int, the random starts added because no point of the others
        certified (:data:`..starts.FALLBACK_RANDOM_STARTS`, the last rows of ``start_s``; 0: none)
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
    restored: dict = field(default_factory=dict)
    fallback_starts: int = 0

    @property
    def all_runs(self) -> list:
        """The runs, then the restarts, the repriced runs and the restored ones."""
        return [
            *self.runs,
            *self.restarts.values(),
            *self.repriced.values(),
            *self.restored.values(),
        ]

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
    n_fallback_starts: int = FALLBACK_RANDOM_STARTS,
) -> PeakSQPResult:
    """Run the local SQP from every start; return the cheapest point the checker passes.

    If none passes, ``n_fallback_starts`` more random starts run too.
    """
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
    limits = {"tolerance": tolerance, "max_iterations": max_iterations}
    attempt = _attempt(model, rows, first_owner=0, **limits)
    fallback = 0
    if not attempt.certified and n_fallback_starts > 0:
        # No point of the default starts passes the checker, restored ones included: run
        # the fallback starts (with restarts only). On varied task 36622 (10 segments,
        # the joint range pulled in) every run of the four starts, and its restart,
        # repriced and restored runs, stopped 3e-3 to 1.5e-2 outside the range: a local
        # infeasibility of the SQP's merit. IPOPT from the same starts reaches the
        # optimum, and so do the SQP's runs from 3 of the 8. Every answer that certifies
        # without them is unchanged.
        more = fallback_start_rows(problem, seed, n_fallback_starts)
        second = _attempt(model, more, first_owner=len(rows), fallback=True, **limits)
        attempt, rows, fallback = attempt.merged(second), np.concatenate([rows, more]), len(more)
    totals = np.full(len(attempt.runs), np.nan)
    for end in attempt.ends:
        if end.certified:
            totals[end.owner] = np.fmin(totals[end.owner], end.answer_s.sum())
    if attempt.certified:
        best = min(attempt.certified, key=lambda t: float(t.sum()))
    else:
        best = min(attempt.ends, key=lambda end: end.violation).times_s
    return PeakSQPResult(
        times_s=best,
        certified=bool(attempt.certified),
        violation=_violation(problem, best),
        start_s=rows,
        runs=attempt.runs,
        outcome_total_s=totals,
        wall_time_s=time.perf_counter() - wall_start,
        restarts=attempt.restarts,
        repriced=attempt.repriced,
        restored=attempt.restored,
        fallback_starts=fallback,
    )


@dataclass
class _Attempt:
    """The runs from some starts (owners ``first_owner`` on) and their judged ends."""

    runs: list
    restarts: dict
    repriced: dict
    restored: dict
    ends: list
    certified: list  # the certified points: ends (scaled if outside) and starts

    def merged(self, later: _Attempt) -> _Attempt:
        return _Attempt(
            [*self.runs, *later.runs],
            self.restarts | later.restarts,
            self.repriced | later.repriced,
            self.restored | later.restored,
            [*self.ends, *later.ends],
            [*self.certified, *later.certified],
        )


def _attempt(
    model: PeakModel, rows, *, first_owner: int, tolerance, max_iterations, fallback=False
) -> _Attempt:
    """Run every start, restart the runs stopped outside (``_restarts``); unless
    ``fallback``, also reprice the restarts stopped outside and restore if nothing
    certifies (``_repriced``, ``_restored``). Judge every end.

    The fallback's starts skip the last two: on the tasks where nothing certifies, most
    of them infeasible, those cost the most (varied task 30028: 1.1 s against 0.4 s).
    """
    problem = model.problem
    runs = run_lockstep(model, rows, tolerance=tolerance, max_iterations=max_iterations)
    restarts = _restarts(model, runs, tolerance=tolerance, max_iterations=max_iterations)
    repriced = {}
    if not fallback:
        repriced = _repriced(
            model, rows, restarts, tolerance=tolerance, max_iterations=max_iterations
        )
    owned = [*enumerate(runs), *restarts.items(), *repriced.items()]  # (start index, run)
    ends = _judged_ends(problem, owned, tolerance)
    clipped = np.clip(rows, *problem.time_bounds_s)
    start_violation = problem.evaluate(clipped, unlimited_peaks=False).check.max_violation
    passed = start_violation <= tolerance
    passed_starts = [times for times, ok in zip(clipped, passed, strict=True) if ok]
    restored = {}
    if not fallback and not passed_starts and not any(end.certified for end in ends):
        restored = _restored(model, owned, tolerance=tolerance, max_iterations=max_iterations)
        ends += _judged_ends(problem, list(restored.items()), tolerance)
    certified = [end.answer_s for end in ends if end.certified] + passed_starts
    if first_owner:  # number the starts after the earlier attempt's
        restarts, repriced, restored = (
            {first_owner + i: run for i, run in d.items()} for d in (restarts, repriced, restored)
        )
        ends = [replace(end, owner=first_owner + end.owner) for end in ends]
    return _Attempt(runs, restarts, repriced, restored, ends, certified)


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


@dataclass(frozen=True)
class _End:
    """A run's end as the exact checker judged it."""

    owner: int  # the start's index
    times_s: np.ndarray  # the run's end
    violation: float  # the checker's max_violation there
    answer_s: np.ndarray  # the end, or the end scaled exactly if it was outside
    certified: bool  # the checker passes answer_s


def _judged_ends(problem: SegmentTimeProblem, owned: list, tolerance: float) -> list[_End]:
    """The ends of the runs ``owned`` ((start index, LocalRun) pairs), judged in one call."""
    if not owned:
        return []
    ends = np.array([run.times_s for _, run in owned])
    violations = problem.evaluate(ends, unlimited_peaks=False).check.max_violation
    judged = []
    for (owner, _), times, violation in zip(owned, ends, violations, strict=True):
        answer, certified = _certified_point(problem, times, violation, tolerance)
        judged.append(_End(owner, times, float(violation), answer, certified))
    return judged


def _restored(model: PeakModel, owned: list, *, tolerance: float, max_iterations: int) -> dict:
    """Run again, from its least violating end brought inside (:func:`.restoration.restore`),
    every start whose end can be restored.

    For when no point passes the checker: on varied tasks 35641 and 35878 every run,
    restart and repriced run stopped outside (the closest 4.2e-6 and 4.1e-8), with a
    time on its upper bound, so no scaling could certify them; restored and run again,
    each reached IPOPT's certified optimum. Returns {start index: the new run}.
    """
    closest: dict = {}  # start index -> its least violating run
    for owner, run in owned:
        if owner not in closest or run.violation < closest[owner].violation:
            closest[owner] = run
    restored = {owner: restore(model, run.times_s) for owner, run in sorted(closest.items())}
    restored = {owner: times for owner, times in restored.items() if times is not None}
    if not restored:
        return {}
    points = np.array(list(restored.values()))
    again = run_lockstep(model, points, tolerance=tolerance, max_iterations=max_iterations)
    return dict(zip(restored, again, strict=True))


def _certified_point(problem, times, violation: float, tolerance: float):
    """(times, certified): a run's end as the checker judged it, scaled exactly if outside."""
    if violation <= tolerance:
        return times, True
    scaled, _, certified = certify_by_scaling(problem, times, tolerance=tolerance)
    return scaled, certified
