"""Feasibility restoration: the shortest steps in the times that bring a point inside.

A run that the line search stops just outside the limits is often next to the optimum
(varied task 35878: 4.1e-8 outside and 3e-8 below IPOPT's certified total), and when a
time sits on its upper bound the exact time scaling cannot bring it inside. A Gauss-
Newton step on the near-active exact peaks can:

    min |d|^2 / 2   s.t.   g + G d <= -margin,   lower <= t + d <= upper

(the SQP's rows, :mod:`.reduction`, without the objective), repeated from the new point
until the model's rows are within ``FEASIBILITY_TARGET``. The step is the least change
of the times that meets the rows to first order; near a point outside by e it moves the
total by about e times the rows' multipliers, so a local SQP run from the restored
point (:mod:`.solve`) finishes the descent inside.
"""

from __future__ import annotations

import numpy as np

from .local import FEASIBILITY_TARGET, _box_rows, qp_rows
from .qp import solve_dense_qp
from .reduction import PeakModel

__all__ = ["MAX_RESTORATION_STEPS", "restore"]

#: Gauss-Newton steps before giving up on a point. On the two tasks that needed it
#: (varied 35641 and 35878) the starts' least violating ends took 1 to 3 steps from 4e-8
#: to 2.2e-4 outside; from two ends 1.2e-3 and 5.6e-3 outside the first step's rows
#: were inconsistent (no step in the box meets them to first order).
MAX_RESTORATION_STEPS = 10
#: How far inside the rows each step aims (a tenth of the target): a step that lands
#: within the rows' curvature of their linearisation is then still inside the target;
#: where it is not, the next step starts from there.
MARGIN = 0.1 * FEASIBILITY_TARGET


def restore(model: PeakModel, times_s) -> np.ndarray | None:
    """Return a point within ``FEASIBILITY_TARGET`` by the model's rows, reached from
    ``times_s`` by least-norm steps, or None (a step's rows are inconsistent, or
    ``MAX_RESTORATION_STEPS`` did not suffice)."""
    lower, upper = model.problem.time_bounds_s
    times = np.clip(np.asarray(times_s, dtype=float), lower, upper)
    for _ in range(MAX_RESTORATION_STEPS + 1):
        point = model.linearise(times)
        if point.max_violation <= FEASIBILITY_TARGET:
            return times
        step = _least_norm_step(point, lower, upper)
        if step is None:
            return None
        times = np.clip(times + step, lower, upper)
    return None


def _least_norm_step(point, lower, upper) -> np.ndarray | None:
    _, gradients, values = qp_rows(point)  # the SQP's own rows
    times = point.times_s
    n = times.size
    matrix = np.concatenate([gradients, _box_rows(n)])
    bounds = np.concatenate([-values - MARGIN, upper - times, times - lower])
    try:
        solution = solve_dense_qp(np.eye(n), np.zeros(n), matrix, bounds)
    except RuntimeError:  # NNLS out of iterations
        return None
    return None if solution is None else solution.x
