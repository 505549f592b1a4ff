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
from scipy.linalg import lapack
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
    chol_inverse = _cholesky_factor_inverse(hessian)  # L^-1
    unconstrained = -(chol_inverse.T @ (chol_inverse @ gradient))  # -H^-1 c
    stacked = np.empty((n + 1, matrix.shape[0]))  # M = [E'; f'], (n + 1, m)
    np.matmul(chol_inverse, matrix.T, out=stacked[:n])
    np.negative(stacked[:n], out=stacked[:n])
    np.matmul(matrix, unconstrained, out=stacked[n])
    stacked[n] -= upper
    target = np.zeros(n + 1)
    target[-1] = 1.0
    weights, _ = nnls(stacked, target, maxiter=max(50, 10 * stacked.shape[1]))
    residual = stacked @ weights - target
    if residual @ residual <= INFEASIBLE_RESIDUAL**2 or residual[-1] >= 0.0:
        return None
    y = -residual[:n] / residual[-1]
    x = chol_inverse.T @ y + unconstrained
    return QPSolution(x, -weights / residual[-1])


def _cholesky_factor_inverse(hessian: np.ndarray) -> np.ndarray:
    """L^-1 of H = L L' by LAPACK's potrf and trtri: n is a handful, so one small
    triangular inverse beats triangular solves, and the bare LAPACK calls cost a fifth
    of ``np.linalg``'s (which inverts L as a general matrix)."""
    factor, info = lapack.dpotrf(hessian, lower=1, clean=1)
    if info == 0:
        factor, info = lapack.dtrtri(factor, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError("the QP's Hessian is not positive definite")
    return factor
