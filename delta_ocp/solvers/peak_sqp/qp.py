"""A small dense strictly convex QP, solved exactly by non-negative least squares.

    minimise  c'x + x'Hx / 2   subject to   C x <= u,      H positive definite

With H = L L' and y = L'x + L^-1 c the objective is |y|^2 / 2 up to a constant, and
the rows become E y >= f with E = -C L^-T, f = -(u + C H^-1 c): a least-distance
program. Lawson and Hanson (Solving Least Squares Problems, ch. 23) solve it with one
NNLS, min |M z - e| over z >= 0 with M = [E'; f'] and e = (0, ..., 0, 1): the
program is infeasible exactly when the residual r = M z - e vanishes, and otherwise
y = -r[:n] / r[n], with the multipliers of the rows lambda = -z / r[n] >= 0.
This is the subproblem solver of SLSQP; here it serves a handful of variables (the
segment times) and some dozens of rows, where it takes tens of microseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

__all__ = ["QPSolution", "solve_dense_qp"]

#: Residual norm below which the rows count as inconsistent (the NNLS residual of a
#: feasible program is 1 / (1 + |f_A|^2)^(1/2)-ish, far from 0).
INFEASIBLE_RESIDUAL = 1e-10


@dataclass(frozen=True)
class QPSolution:
    """x (n,) and the rows' multipliers (m,) >= 0 of C x <= u."""

    x: np.ndarray
    multipliers: np.ndarray


def solve_dense_qp(hessian, gradient, matrix, upper) -> QPSolution | None:
    """Return the minimiser of c'x + x'Hx/2 subject to C x <= u, or None if infeasible.

    Parameters
    ----------
    hessian : ndarray (n, n), symmetric positive definite
    gradient : ndarray (n,)
    matrix : ndarray (m, n)
    upper : ndarray (m,)

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``hessian`` is not positive definite.
    """
    hessian = np.asarray(hessian, dtype=float)
    gradient = np.asarray(gradient, dtype=float)
    matrix = np.asarray(matrix, dtype=float)
    upper = np.asarray(upper, dtype=float)
    n = gradient.size
    # n is a handful: one small inverse of the Cholesky factor beats triangular solves.
    chol_inverse = np.linalg.inv(np.linalg.cholesky(hessian))  # L^-1
    unconstrained = -(chol_inverse.T @ (chol_inverse @ gradient))  # -H^-1 c
    rows = -(chol_inverse @ matrix.T)  # E' (n, m)
    bound = matrix @ unconstrained - upper  # f
    stacked = np.vstack([rows, bound[None, :]])  # M (n + 1, m)
    target = np.zeros(n + 1)
    target[-1] = 1.0
    weights, _ = nnls(stacked, target, maxiter=max(50, 10 * stacked.shape[1]))
    residual = stacked @ weights - target
    if np.linalg.norm(residual) <= INFEASIBLE_RESIDUAL or residual[-1] >= 0.0:
        return None
    y = -residual[:n] / residual[-1]
    x = chol_inverse.T @ y + unconstrained
    return QPSolution(x, -weights / residual[-1])
