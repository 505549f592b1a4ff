"""The linear system A(t) a = b of a piecewise polynomial in joint space.

Every segment k is written in its normalised time s = tau / t_k in [0, 1]:
``q_k(s) = sum_m c_km s^m``, so ``d^r q / d tau^r = q_k^(r)(s) / t_k^r``. The
conditions are: position, zero velocity and zero acceleration at both ends, and
at each interior knot the knot position from both sides plus continuity of
velocity and acceleration. Multiplying each continuity row by t_{k-1} (resp.
t_{k-1}^2) leaves A depending only on the ratios rho_k = t_{k-1} / t_k:

    A(t) = A0 + sum_k rho_k A1_k + sum_k rho_k^2 A2_k,     b = S q_knots

This one structure is evaluated by NumPy (batched over many time vectors) and
by CasADi (symbolic in the times), so the two can only disagree by rounding.
Because A depends on ratios only, scaling every t_k by lambda leaves the
normalised coefficients unchanged: velocities scale by 1/lambda, accelerations
by 1/lambda^2 and jerks by 1/lambda^3 exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .errors import DegreeSequenceError

__all__ = [
    "DEFAULT_DEGREES",
    "SplineStructure",
    "build_coefficient_function",
    "solve_coefficients",
    "spline_structure",
]

DEFAULT_DEGREES = (4, 3, 3, 4)


@dataclass(frozen=True)
class SplineStructure:
    """Constant parts of A(t) and b for one degree sequence.

    Attributes
    ----------
    degrees : tuple of int, length n
    offsets : tuple of int, length n + 1; segment k's coefficients are
        ``a[offsets[k]:offsets[k + 1]]`` (lowest power first).
    a0 : ndarray (N, N); a1, a2 : ndarray (n - 1, N, N); select : ndarray (N, n + 1)
    """

    degrees: tuple[int, ...]
    offsets: tuple[int, ...]
    a0: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    select: np.ndarray

    @property
    def n_segments(self) -> int:
        """Number of polynomial segments n."""
        return len(self.degrees)

    @property
    def n_unknowns(self) -> int:
        """Total number of coefficients per joint, N = sum(degree + 1)."""
        return self.offsets[-1]

    @property
    def max_degree(self) -> int:
        """Highest degree in the sequence."""
        return max(self.degrees)

    def matrix(self, segment_times_s) -> np.ndarray:
        """Return A for a batch of time vectors, shape (B, N, N) from (B, n)."""
        times = np.asarray(segment_times_s, dtype=float)
        ratios = times[:, :-1] / times[:, 1:]
        return (
            self.a0
            + np.einsum("bk,kij->bij", ratios, self.a1)
            + np.einsum("bk,kij->bij", ratios**2, self.a2)
        )


def _deriv_row(degree: int, order: int, s: float) -> np.ndarray:
    """Row of d^order/ds^order of [1, s, ..., s^degree] at s (0 or 1)."""
    row = np.zeros(degree + 1)
    for m in range(order, degree + 1):
        falling = np.prod(np.arange(m, m - order, -1)) if order else 1.0
        row[m] = falling * s ** (m - order)
    return row


def _check_degrees(degrees) -> tuple[int, ...]:
    try:
        degrees = tuple(int(d) for d in degrees)
    except (TypeError, ValueError) as exc:
        raise DegreeSequenceError(
            f"degrees must be a sequence of integers, got {degrees!r}"
        ) from exc
    if not degrees or any(d < 1 for d in degrees):
        raise DegreeSequenceError(f"degrees must be non-empty and each >= 1, got {degrees!r}")
    unknowns = sum(d + 1 for d in degrees)
    conditions = 4 * len(degrees) + 2
    if unknowns != conditions:
        diff = unknowns - conditions
        what = f"{diff} unknown(s) too many" if diff > 0 else f"{-diff} condition(s) missing"
        raise DegreeSequenceError(
            f"degree sequence {'-'.join(map(str, degrees))} has {unknowns} unknowns but "
            f"{conditions} conditions (zero end velocity/acceleration, knot positions, C2 "
            f"interior knots): {what}; use e.g. 4-3-3-4, 4-3-4 or 3-5-3"
        )
    return degrees


@lru_cache(maxsize=32)
def spline_structure(degrees=DEFAULT_DEGREES) -> SplineStructure:
    """Return the constant structure of A(t), b for ``degrees`` (validated, cached).

    Raises
    ------
    DegreeSequenceError
        If the number of unknowns differs from the number of conditions, or A is
        singular for this sequence.
    """
    degrees = _check_degrees(degrees)
    n = len(degrees)
    offsets = tuple(int(v) for v in np.concatenate([[0], np.cumsum([d + 1 for d in degrees])]))
    size = offsets[-1]
    a0 = np.zeros((size, size))
    a1 = np.zeros((max(n - 1, 0), size, size))
    a2 = np.zeros_like(a1)
    select = np.zeros((size, n + 1))
    row = 0

    def put(matrix, seg, coeffs):
        matrix[row, offsets[seg] : offsets[seg + 1]] += coeffs

    first, last = 0, n - 1
    for order in (0, 1, 2):  # start: position, zero velocity, zero acceleration
        put(a0, first, _deriv_row(degrees[first], order, 0.0))
        select[row, 0] = 1.0 if order == 0 else 0.0
        row += 1
    for knot in range(1, n):  # interior knot between segments knot-1 and knot
        left, right = knot - 1, knot
        put(a0, left, _deriv_row(degrees[left], 0, 1.0))
        select[row, knot] = 1.0
        row += 1
        put(a0, right, _deriv_row(degrees[right], 0, 0.0))
        select[row, knot] = 1.0
        row += 1
        # t_left * (q_left'(1)/t_left - q_right'(0)/t_right) = 0
        put(a0, left, _deriv_row(degrees[left], 1, 1.0))
        put(a1[knot - 1], right, -_deriv_row(degrees[right], 1, 0.0))
        row += 1
        put(a0, left, _deriv_row(degrees[left], 2, 1.0))
        put(a2[knot - 1], right, -_deriv_row(degrees[right], 2, 0.0))
        row += 1
    for order in (0, 1, 2):  # end: position, zero velocity, zero acceleration
        put(a0, last, _deriv_row(degrees[last], order, 1.0))
        select[row, n] = 1.0 if order == 0 else 0.0
        row += 1
    assert row == size
    structure = SplineStructure(degrees, offsets, a0, a1, a2, select)
    for array in (a0, a1, a2, select):
        array.setflags(write=False)
    if np.linalg.cond(structure.matrix(np.ones((1, n)))[0]) > 1e12:
        raise DegreeSequenceError(
            f"degree sequence {'-'.join(map(str, degrees))} counts right but its system is "
            "singular; use e.g. 4-3-3-4, 4-3-4 or 3-5-3"
        )
    return structure


def solve_coefficients(segment_times_s, knots_rad, degrees=DEFAULT_DEGREES) -> np.ndarray:
    """Return normalised coefficients, shape (B, n, D + 1, J), zero-padded to degree D.

    Parameters
    ----------
    segment_times_s : array_like, shape (B, n) or (n,), all > 0
    knots_rad : array_like, shape (n + 1, J); J joints share one factorisation of A.
    degrees : sequence of int, length n
    """
    structure = spline_structure(tuple(degrees))
    times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))
    knots = np.asarray(knots_rad, dtype=float)
    rhs = structure.select @ knots  # (N, J)
    flat = np.linalg.solve(
        structure.matrix(times), np.broadcast_to(rhs, (times.shape[0], *rhs.shape))
    )
    return unflatten_coefficients(flat, structure)


def unflatten_coefficients(flat: np.ndarray, structure: SplineStructure) -> np.ndarray:
    """Return (B, n, D + 1, J) padded coefficients from the stacked (B, N, J) vector."""
    batch, _, joints = flat.shape
    out = np.zeros((batch, structure.n_segments, structure.max_degree + 1, joints))
    for k, degree in enumerate(structure.degrees):
        out[:, k, : degree + 1] = flat[:, structure.offsets[k] : structure.offsets[k + 1]]
    return out


def build_coefficient_function(degrees=DEFAULT_DEGREES, n_joints: int = 3) -> ca.Function:
    """Return ``spline_coefficients(segment_times_s[n], knots_rad[n+1, J]) -> coefficients[N, J]``.

    The stacked normalised coefficients (segment k at rows offsets[k]:offsets[k+1],
    lowest power first), from the same A0/A1/A2 structure as the NumPy solve.
    """
    structure = spline_structure(tuple(degrees))
    n = structure.n_segments
    times = ca.SX.sym("segment_times_s", n)
    knots = ca.SX.sym("knots_rad", n + 1, n_joints)
    matrix = symbolic_matrix(structure, times)
    coefficients = ca.solve(matrix, ca.DM(structure.select) @ knots)
    return ca.Function(
        "spline_coefficients",
        [times, knots],
        [coefficients],
        ["segment_times_s", "knots_rad"],
        ["coefficients"],
    )


def symbolic_matrix(structure: SplineStructure, times) -> ca.SX:
    """Return A(t) as a CasADi expression of the (n,) symbolic segment times."""
    matrix = ca.DM(structure.a0)
    for k in range(structure.n_segments - 1):
        ratio = times[k] / times[k + 1]
        matrix = matrix + ratio * ca.DM(structure.a1[k]) + ratio**2 * ca.DM(structure.a2[k])
    return matrix
