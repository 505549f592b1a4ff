"""One local SQP run on the segment times, from one start, to a certified point.

Each iteration linearises every near-active exact peak (:mod:`.reduction`), solves

    min 1'd + d'Bd / 2   s.t.  g + G d <= 0,   lower <= t + d <= upper,   |d| <= radius

by :mod:`.qp`, and takes the longest step alpha in 1, 1/2, 1/4, ... that lowers the
exact l-infinity merit sum(t) + nu max(0, max_violation) enough (Armijo), with nu kept
above 1.5 times the sum of the multipliers (an exact penalty). A linearisation with no
feasible step (far from feasible, bounds active) gets the elastic QP: the rows relaxed
by one slack zeta >= 0 at a price of ``ELASTIC_PRICE`` totals per unit.

B is a damped BFGS approximation (Powell) of the Lagrangian's Hessian. Its gradient
difference follows each active peak to the nearest candidate of the same polynomial at
the new point (``Linearisation.same_peak``): the gradient of the reduced constraint,
whose curvature includes the peak's motion in s, not that of a row at fixed s.

The run stops when a step no longer moves the times (relative ``STEP_TOLERANCE``) at a
point inside ``FEASIBILITY_TARGET``, when the line search fails, or at
``max_iterations``. It returns its cheapest iterate within the caller's tolerance, by
the model's own rows; the caller certifies it with the exact checker.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .qp import solve_dense_qp
from .reduction import Linearisation, PeakModel

__all__ = ["LocalRun", "run_local_sqp"]

#: Relative step, max|d| / max(t), below which the iterate has converged.
STEP_TOLERANCE = 1e-11
#: Violation the run drives to before it may stop on a small step (below the certificate's).
FEASIBILITY_TARGET = 1e-12
#: Step halvings of the line search before it gives up.
MAX_HALVINGS = 30
#: Armijo fraction of the predicted merit decrease.
ARMIJO = 1e-4
#: Slack price in the elastic QP, in units of the current total time.
ELASTIC_PRICE = 100.0
#: Largest step per time, as a fraction of the bound width.
RADIUS_FRACTION = 0.5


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
    lower, upper = model.problem.time_bounds_s
    radius = RADIUS_FRACTION * (upper - lower)
    point = model.linearise(np.clip(np.asarray(start_s, dtype=float), lower, upper))
    n = point.times_s.size
    initial = np.eye(n) / float(np.mean(point.times_s))
    hessian = initial.copy()
    penalty, count, best = 1.0, 1, _Best(tolerance)
    best.offer(point)
    reason, iterations = "iteration cap", 0
    while iterations < max_iterations:
        step = _qp_step(point, hessian, lower, upper, radius)
        if step is None and not np.allclose(hessian, initial):  # retry from a fresh model
            hessian = initial.copy()
            step = _qp_step(point, hessian, lower, upper, radius)
        if step is None:
            reason = "qp failed"
            break
        direction, multipliers = step
        iterations += 1
        penalty = max(penalty, 1.5 * float(multipliers.sum()) + 1e-6)
        trial, tried = _line_search(model, point, direction, penalty)
        count += tried
        if trial is None:
            reason = "line search"
            break
        best.offer(trial)
        moved = np.max(np.abs(trial.times_s - point.times_s))
        hessian = _bfgs_update(hessian, point, trial, multipliers)
        point = trial
        if moved <= STEP_TOLERANCE * np.max(point.times_s) and (
            point.max_violation <= FEASIBILITY_TARGET
        ):
            reason = "converged"
            break
    chosen = best.point
    return LocalRun(chosen.times_s, chosen.max_violation, iterations, count, reason)


def _qp_step(point: Linearisation, hessian, lower, upper, radius):
    """(d, multipliers of the kept rows) of the QP, elastic if the rows are inconsistent.

    None when neither QP can be solved (NNLS out of iterations, B not positive definite).
    """
    try:
        return _plain_or_elastic_step(point, hessian, lower, upper, radius)
    except (RuntimeError, np.linalg.LinAlgError):
        return None


def _plain_or_elastic_step(point: Linearisation, hessian, lower, upper, radius):
    times = point.times_s
    n = times.size
    rows = point.kept
    gradients = point.gradients[rows]
    values = point.values[rows]
    step_low = np.maximum(lower - times, -radius)
    step_high = np.minimum(upper - times, radius)
    identity = np.eye(n)
    matrix = np.vstack([gradients, identity, -identity])
    bounds = np.concatenate([-values, step_high, -step_low])
    solution = solve_dense_qp(hessian, np.ones(n), matrix, bounds)
    if solution is not None:
        return solution.x, solution.multipliers[: rows.size]
    return _elastic_step(point, hessian, gradients, values, step_low, step_high)


def _elastic_step(point, hessian, gradients, values, step_low, step_high):
    """The QP with its peak rows relaxed by one priced slack zeta >= 0."""
    n = point.times_s.size
    price = ELASTIC_PRICE * float(point.times_s.sum())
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


def _line_search(model: PeakModel, point: Linearisation, direction, penalty):
    """Return (accepted linearisation or None, number of trial points)."""
    lower, upper = model.problem.time_bounds_s
    base = _merit(point, penalty)
    # The merit model's decrease: -1'd + nu * (violation now - 0 after a full QP step).
    predicted = -float(direction.sum()) + penalty * max(point.max_violation, 0.0)
    alpha = 1.0
    for tried in range(1, MAX_HALVINGS + 1):
        trial = model.linearise(np.clip(point.times_s + alpha * direction, lower, upper))
        if _merit(trial, penalty) <= base - ARMIJO * alpha * max(predicted, 0.0):
            return trial, tried
        alpha *= 0.5
    return None, MAX_HALVINGS


def _bfgs_update(hessian, old: Linearisation, new: Linearisation, multipliers):
    """Damped BFGS (Powell) with the reduced constraints' gradient difference."""
    step = new.times_s - old.times_s
    rows = old.kept
    active = multipliers > 0.0
    weights, old_rows = multipliers[active], rows[active]
    old_gradient = weights @ old.gradients[old_rows] if old_rows.size else 0.0
    new_rows = new.same_peak(old_rows, old.points[old_rows])
    new_gradient = weights @ new.gradients[new_rows] if old_rows.size else 0.0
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
