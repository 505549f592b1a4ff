"""One local SQP run on the segment times, from one start, to a certified point.

Each iteration linearises every near-active exact peak (:mod:`.reduction`), solves

    min 1'd + d'Bd / 2   s.t.  g + G d <= 0,   lower <= t + d <= upper,   |d| <= radius

by :mod:`.qp` (rows that no step can move, met to rounding, left out: ``_steady_rows``),
and takes the longest step alpha in 1, 1/2, 1/4, ... that lowers the
exact l-infinity merit sum(t) + nu max(0, max_violation) enough (Armijo), with nu kept
above 1.5 times the sum of the multipliers (an exact penalty). A linearisation with no
feasible step (far from feasible, bounds active) gets the elastic QP: the rows relaxed
by one slack zeta >= 0 at a price of ``ELASTIC_PRICE`` totals per unit (a run's
``elastic_price``: the reruns of :mod:`.solve` use ``REPRICED_ELASTIC_PRICE``).

B is a damped BFGS approximation (Powell) of the Lagrangian's Hessian. Its gradient
difference follows each active peak to the nearest candidate of the same polynomial at
the new point (``Linearisation.same_peak``): the gradient of the reduced constraint,
whose curvature includes the peak's motion in s, not that of a row at fixed s.

The run stops when the QP's step (or the step taken) is below ``STEP_TOLERANCE`` of the
times at a point inside ``FEASIBILITY_TARGET``, when the line search fails, or at
``max_iterations``. It returns its cheapest iterate within the caller's tolerance, by
the model's own rows; the caller certifies it with the exact checker.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .qp import solve_dense_qp
from .reduction import Linearisation, PeakModel

__all__ = ["LocalRun", "run_local_sqp", "run_lockstep"]

#: Relative step, max|d| / max(t), below which the iterate has converged: the QP's step
#: is the distance to the local optimum to first order, far below the 1e-7 of the
#: never-miss tests (steps of 1e-11 and less were seen to stall on the merit's rounding).
STEP_TOLERANCE = 1e-9
#: Relative step below which the line search stops halving: no representable progress.
SMALLEST_STEP = 1e-15
#: Violation the run drives to before it may stop on a small step (below the certificate's).
FEASIBILITY_TARGET = 1e-12
#: Step halvings of the line search before it gives up.
MAX_HALVINGS = 30
#: Armijo fraction of the predicted merit decrease.
ARMIJO = 1e-4
#: Slack price in the elastic QP, in units of the current total time.
ELASTIC_PRICE = 100.0
#: The slack price of a start run again because it and its restart stopped outside
#: (``solve._repriced``): ten times ``ELASTIC_PRICE``, the classic raise of an exact
#: penalty that is too low. The penalty follows the elastic QP's multipliers, which the
#: price bounds, so the merit can prefer an infeasible point: on varied tasks 32586 and
#: 32808 (15 and 16 segments) every run stopped 2.2e-3 to 1e-2 outside at totals 1.40 to
#: 1.61 s, where the limits cost 0.6 s more (the optimum is 2.01 s), about 125 totals per
#: unit of violation.
REPRICED_ELASTIC_PRICE = 1e3
#: Largest step per time, as a fraction of the bound width.
RADIUS_FRACTION = 0.5
#: A kept row whose gradient is below this fraction of the largest kept gradient is
#: rounding noise (see ``_steady_rows``).
STEADY_GRADIENT = 1e-12


@dataclass(frozen=True)
class LocalRun:
    """What one local SQP run gave.

    Attributes
    ----------
    times_s : ndarray (n,), the cheapest iterate within tolerance, else the least violating
    violation : float, its max_violation by the model's rows
    iterations : int, QP steps taken
    linearisations : int, time vectors whose rows were computed (line search included)
    reason : str, why it stopped ("converged", "line search", "iteration cap")
    """

    times_s: np.ndarray
    violation: float
    iterations: int
    linearisations: int
    reason: str


class _Best:
    """The cheapest iterate within tolerance so far, else the least violating."""

    def __init__(self, tolerance: float) -> None:
        self.tolerance = tolerance
        self.point: Linearisation | None = None

    def offer(self, point: Linearisation) -> None:
        if self.point is None or self._key(point) < self._key(self.point):
            self.point = point

    def _key(self, point: Linearisation):
        feasible = point.max_violation <= self.tolerance
        return (0, float(point.times_s.sum())) if feasible else (1, point.max_violation)


def run_local_sqp(model: PeakModel, start_s, *, tolerance: float, max_iterations: int) -> LocalRun:
    """Run the SQP from ``start_s`` (clipped into the bounds); see the module doc."""
    starts = np.asarray(start_s, dtype=float)[None]
    return run_lockstep(model, starts, tolerance=tolerance, max_iterations=max_iterations)[0]


class _Run:
    """One start's state between iterations."""

    def __init__(self, point: Linearisation, tolerance: float, elastic_price: float) -> None:
        self.point = point
        self.elastic_price = elastic_price
        self.initial = np.eye(point.times_s.size) / float(np.mean(point.times_s))
        self.hessian = self.initial.copy()
        self.penalty = 1.0
        self.best = _Best(tolerance)
        self.best.offer(point)
        self.iterations = 0
        self.linearisations = 1
        self.reason: str | None = None
        self.direction = self.multipliers = None
        self.alpha = 1.0

    def result(self) -> LocalRun:
        chosen = self.best.point
        reason = self.reason or "iteration cap"
        return LocalRun(
            chosen.times_s, chosen.max_violation, self.iterations, self.linearisations, reason
        )


def run_lockstep(
    model: PeakModel,
    starts_s,
    *,
    tolerance: float,
    max_iterations: int,
    elastic_price: float = ELASTIC_PRICE,
) -> list[LocalRun]:
    """Run the SQP from every start (S, n) at once, one batched linearisation per round.

    The starts do not interact: each has its own iterate, model Hessian, penalty and
    step length, and gives what it would alone, to rounding. Batching only shares the
    NumPy calls, which for a few segments cost more in overhead than in arithmetic.
    """
    lower, upper = model.problem.time_bounds_s
    radius = RADIUS_FRACTION * (upper - lower)
    first = model.linearise_batch(np.clip(np.asarray(starts_s, dtype=float), lower, upper))
    runs = [_Run(first.point(i), tolerance, elastic_price) for i in range(first.times_s.shape[0])]
    while True:
        live = [run for run in runs if run.reason is None and run.iterations < max_iterations]
        if not live:
            break
        for run in live:
            _take_qp_step(run, lower, upper, radius)
            if run.reason is None and _at_optimum(run):
                run.reason = "converged"
        searching = [run for run in live if run.reason is None]
        accepted = _lockstep_line_search(model, searching)
        for run, trial in accepted:
            _accept(run, trial)
    return [run.result() for run in runs]


def _at_optimum(run: _Run) -> bool:
    """The QP's step is below the tolerance at a feasible point: a KKT point to first order."""
    small = np.abs(run.direction).max() <= STEP_TOLERANCE * run.point.times_s.max()
    return bool(small and run.point.max_violation <= FEASIBILITY_TARGET)


def _take_qp_step(run: _Run, lower, upper, radius) -> None:
    step = _qp_step(run.point, run.hessian, lower, upper, radius, run.elastic_price)
    if step is None and not np.array_equal(run.hessian, run.initial):  # retry: fresh model
        run.hessian = run.initial.copy()
        step = _qp_step(run.point, run.hessian, lower, upper, radius, run.elastic_price)
    if step is None:
        run.reason = "qp failed"
        return
    run.direction, run.multipliers = step
    run.iterations += 1
    run.penalty = max(run.penalty, 1.5 * float(run.multipliers.sum()) + 1e-6)
    run.alpha = 1.0


def _lockstep_line_search(model: PeakModel, runs: list[_Run]) -> list[tuple[_Run, Linearisation]]:
    """Backtrack every run's step at once: one batched linearisation per halving.

    A run accepts the first alpha in 1, 1/2, ... whose exact merit falls by the Armijo
    fraction of the predicted decrease; after ``MAX_HALVINGS`` it stops ("line search").
    """
    lower, upper = model.problem.time_bounds_s
    accepted, pending = [], list(runs)
    for _ in range(MAX_HALVINGS):
        if not pending:
            break
        trials = np.array([run.point.times_s + run.alpha * run.direction for run in pending])
        batch = model.linearise_batch(np.clip(trials, lower, upper))
        still = []
        for index, run in enumerate(pending):
            trial = batch.point(index)
            run.linearisations += 1
            if _merit(trial, run.penalty) <= _merit(
                run.point, run.penalty
            ) - ARMIJO * run.alpha * max(_predicted_decrease(run), 0.0):
                accepted.append((run, trial))
            else:
                run.alpha *= 0.5
                step = run.alpha * np.abs(run.direction).max()
                if step > SMALLEST_STEP * run.point.times_s.max():
                    still.append(run)
                else:
                    run.reason = "line search"
        pending = still
    for run in pending:
        run.reason = "line search"
    return accepted


def _predicted_decrease(run: _Run) -> float:
    """The merit model's decrease: -1'd + nu (violation now - 0 after a full QP step)."""
    return -float(run.direction.sum()) + run.penalty * max(run.point.max_violation, 0.0)


def _accept(run: _Run, trial: Linearisation) -> None:
    run.best.offer(trial)
    moved = np.abs(trial.times_s - run.point.times_s).max()
    run.hessian = _bfgs_update(run.hessian, run.point, trial, run.multipliers)
    run.point = trial
    small_step = moved <= STEP_TOLERANCE * trial.times_s.max()
    if small_step and trial.max_violation <= FEASIBILITY_TARGET:
        run.reason = "converged"


def _qp_step(point: Linearisation, hessian, lower, upper, radius, price: float):
    """(d, multipliers of the kept rows) of the QP, elastic if the rows are inconsistent.

    None when neither QP can be solved (NNLS out of iterations, B not positive definite).
    """
    try:
        return _plain_or_elastic_step(point, hessian, lower, upper, radius, price)
    except (RuntimeError, np.linalg.LinAlgError):
        return None


def _plain_or_elastic_step(point: Linearisation, hessian, lower, upper, radius, price):
    moving, gradients, values = qp_rows(point)
    step = _plain_or_elastic_qp(point, hessian, gradients, values, lower, upper, radius, price)
    if step is None:
        return None
    multipliers = np.zeros(moving.size)  # one per kept row, 0 for the steady ones
    multipliers[moving] = step[1]
    return step[0], multipliers


def qp_rows(point: Linearisation):
    """(mask over the kept rows, gradients, values) of the rows that enter the QP: the
    kept rows less the steady ones (:func:`_steady_rows`)."""
    gradients = point.kept_gradients
    values = point.values[point.kept]
    moving = ~_steady_rows(gradients, values)
    return moving, gradients[moving], values[moving]


def _steady_rows(gradients, values) -> np.ndarray:
    """Rows a step cannot move, met to rounding: out of the QP (they hold for every step).

    A joint-range row at a key point (s = 0 or 1, or a root of q' within rounding of
    it) is the key point's angle, fixed by the path: its gradient is rounding noise,
    and its value too when the key point is on the range's end (the IK accepts it
    there). Kept, such a row lets the QP's multipliers, and so the merit's penalty,
    grow without bound (1e14 and more were seen), and the line search stalls.
    """
    if gradients.size == 0:
        return np.zeros(0, dtype=bool)
    largest = np.abs(gradients).max(axis=1)
    return (largest <= STEADY_GRADIENT * largest.max()) & (values <= FEASIBILITY_TARGET)


def _plain_or_elastic_qp(
    point: Linearisation, hessian, gradients, values, lower, upper, radius, price
):
    times = point.times_s
    n = times.size
    step_low = np.maximum(lower - times, -radius)
    step_high = np.minimum(upper - times, radius)
    matrix = np.concatenate([gradients, _box_rows(n)])
    bounds = np.concatenate([-values, step_high, -step_low])
    solution = solve_dense_qp(hessian, np.ones(n), matrix, bounds)
    if solution is not None:
        return solution.x, solution.multipliers[: values.size]
    return _elastic_step(point, hessian, gradients, values, step_low, step_high, price)


@lru_cache(maxsize=64)
def _box_rows(n: int) -> np.ndarray:
    """[I; -I] (2n, n): the step's bounds as QP rows."""
    rows = np.vstack([np.eye(n), -np.eye(n)])
    rows.setflags(write=False)
    return rows


def _elastic_step(point, hessian, gradients, values, step_low, step_high, price: float):
    """The QP with its peak rows relaxed by one slack zeta >= 0, ``price`` totals per unit."""
    n = point.times_s.size
    price = price * float(point.times_s.sum())
    elastic_hessian = np.zeros((n + 1, n + 1))
    elastic_hessian[:n, :n] = hessian
    elastic_hessian[n, n] = float(np.mean(np.diag(hessian)))
    identity = np.eye(n + 1)[:n]
    matrix = np.vstack(
        [np.hstack([gradients, -np.ones((len(values), 1))]), identity, -identity, -np.eye(n + 1)[n]]
    )
    bounds = np.concatenate([-values, step_high, -step_low, [0.0]])
    solution = solve_dense_qp(elastic_hessian, np.append(np.ones(n), price), matrix, bounds)
    if solution is None:
        return None
    return solution.x[:n], solution.multipliers[: len(values)]


def _merit(point: Linearisation, penalty: float) -> float:
    return float(point.times_s.sum()) + penalty * max(point.max_violation, 0.0)


def _bfgs_update(hessian, old: Linearisation, new: Linearisation, multipliers):
    """Damped BFGS (Powell) with the reduced constraints' gradient difference."""
    step = new.times_s - old.times_s
    active = multipliers > 0.0
    weights, old_rows = multipliers[active], old.kept[active]
    old_gradient = weights @ old.kept_gradients[active] if old_rows.size else 0.0
    new_rows = new.same_peak(old_rows, old.points[old_rows])
    new_gradient = weights @ new.gradients_of(new_rows) if old_rows.size else 0.0
    change = np.asarray(new_gradient - old_gradient, dtype=float) + np.zeros(step.size)
    curvature_step = hessian @ step
    step_curvature = float(step @ curvature_step)
    if step_curvature <= 1e-300:
        return hessian
    along = float(step @ change)
    theta = (
        1.0 if along >= 0.2 * step_curvature else 0.8 * step_curvature / (step_curvature - along)
    )
    change = theta * change + (1.0 - theta) * curvature_step
    return (
        hessian
        - np.outer(curvature_step, curvature_step) / step_curvature
        + np.outer(change, change) / float(step @ change)
    )
