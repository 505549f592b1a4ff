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

Two NumPy solvers of the same conditions are provided. ``method="lu"`` builds A
and calls ``np.linalg.solve``: the reference. ``method="condensed"`` (the default
when every degree is >= 3) eliminates the conditions segment by segment: in its
own normalised time segment k has c0 = q_k, c1 = v_k t_k, c2 = a_k t_k^2 / 2 from
the C2 state (v_k, a_k) it starts in, c3 from its end position, and its powers
>= 4 free. Counting Σ(d + 1) = 4n + 2 leaves exactly 2 free coefficients per
joint, so the start state of each segment is an affine function of those two,
propagated through the segments, and the two end conditions (zero velocity and
acceleration) close a 2 x 2 system solved in closed form. It is the same linear
system eliminated in a fixed order, agreeing with LU to rounding (tested), and
costs a few dozen small NumPy operations instead of a batched 18 x 18 LU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..errors import DegreeSequenceError
from .polynomial import derivative_row

__all__ = [
    "DEFAULT_DEGREES",
    "SOLVE_METHODS",
    "SplineStructure",
    "build_coefficient_function",
    "solve_coefficients",
    "spline_structure",
    "symbolic_condition_matrix",
    "symbolic_condition_residual",
]

DEFAULT_DEGREES = (4, 3, 3, 4)

#: Accepted values of ``solve_coefficients(..., method=...)``.
SOLVE_METHODS = ("auto", "condensed", "lu")

# Normalised end derivatives of a segment from its start state (c1, c2) once c3 is
# eliminated by the end-position condition: q'(1) = 3 Δ - 2 c1 - c2 + Σ_{m>=4} (m - 3) c_m
# and q''(1) = 6 Δ - 6 c1 - 4 c2 + Σ_{m>=4} (m (m - 1) - 6) c_m.
_STATE_MAP = np.array([[-2.0, -1.0], [-6.0, -4.0]])
_STATE_MAP.setflags(write=False)


@dataclass(frozen=True)
class SplineStructure:
    """Constant parts of A(t) and b for one degree sequence.

    Attributes
    ----------
    degrees : tuple of int, length n
    offsets : tuple of int, length n + 1; segment k's coefficients are
        ``a[offsets[k]:offsets[k + 1]]`` (lowest power first).
    a0 : ndarray (m, N); a1, a2 : ndarray (n - 1, m, N); select : ndarray (m, n + 1)
        m = 4 n + 2 conditions on N unknowns (m = N for the square families).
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
    def n_conditions(self) -> int:
        """Number of conditions m (rows of A)."""
        return self.a0.shape[0]

    @property
    def n_free(self) -> int:
        """Unknowns beyond the conditions per joint, N - m (0 for 4-3-3-4)."""
        return self.n_unknowns - self.n_conditions

    @property
    def max_degree(self) -> int:
        """Highest degree in the sequence."""
        return max(self.degrees)

    @cached_property
    def _ratio_basis(self) -> np.ndarray:
        # [A1_1 .. A1_{n-1}, A2_1 .. A2_{n-1}] flattened, so that A(t) is one matmul of
        # [rho, rho^2] (B, 2(n-1)) with it: fewer, larger operations than two einsums.
        size = self.n_unknowns
        basis = np.concatenate([self.a1, self.a2]).reshape(-1, self.n_conditions * size)
        basis.setflags(write=False)
        return basis

    def matrix(self, segment_times_s) -> np.ndarray:
        """Return A for a batch of time vectors, shape (B, m, N) from (B, n)."""
        times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))
        shape = (-1, self.n_conditions, self.n_unknowns)
        ratios = times[:, :-1] / times[:, 1:]
        weights = np.concatenate([ratios, ratios * ratios], axis=1)
        return (weights @ self._ratio_basis).reshape(shape) + self.a0

    @cached_property
    def condensed(self) -> _CondensedPlan | None:
        """Constants of the condensed solve, or None if some degree is < 3."""
        return _condensed_plan(self.degrees)


def parse_degrees(degrees) -> tuple[int, ...]:
    """Return ``degrees`` as a non-empty tuple of integers >= 1, or raise naming them."""
    try:
        degrees = tuple(int(d) for d in degrees)
    except (TypeError, ValueError) as exc:
        raise DegreeSequenceError(
            f"degrees must be a sequence of integers, got {degrees!r}"
        ) from exc
    if not degrees or any(d < 1 for d in degrees):
        raise DegreeSequenceError(f"degrees must be non-empty and each >= 1, got {degrees!r}")
    return degrees


def n_conditions(n_segments: int) -> int:
    """Conditions of a C2 rest-to-rest spline: 3 at each end and 4 per interior knot."""
    return 4 * n_segments + 2


def _check_degrees(degrees) -> tuple[int, ...]:
    degrees = parse_degrees(degrees)
    unknowns = sum(d + 1 for d in degrees)
    conditions = n_conditions(len(degrees))
    if unknowns != conditions:
        diff = unknowns - conditions
        what = f"{diff} unknown(s) too many" if diff > 0 else f"{-diff} condition(s) missing"
        raise DegreeSequenceError(
            f"degree sequence {'-'.join(map(str, degrees))} has {unknowns} unknowns but "
            f"{conditions} conditions (zero end velocity/acceleration, knot positions, C2 "
            f"interior knots): {what}; use e.g. 4-3-3-4, 4-3-4 or 3-5-3, or a family with "
            "free coefficients (delta_ocp.trajectory.family)"
        )
    return degrees


def condition_rows(degrees: tuple[int, ...]) -> SplineStructure:
    """Return the conditions (m = 4 n + 2 rows) on the N = sum(d + 1) coefficients.

    Rows: start position, velocity, acceleration; per interior knot the position
    from both sides and the continuity of velocity and acceleration (multiplied by
    t_left, t_left^2 so only ratios appear); end position, velocity, acceleration.
    Any N >= m is allowed here; :func:`spline_structure` requires N = m.
    """
    n = len(degrees)
    offsets = tuple(int(v) for v in np.concatenate([[0], np.cumsum([d + 1 for d in degrees])]))
    size, rows = offsets[-1], n_conditions(n)
    a0 = np.zeros((rows, size))
    a1 = np.zeros((max(n - 1, 0), rows, size))
    a2 = np.zeros_like(a1)
    select = np.zeros((rows, n + 1))
    row = 0

    def put(matrix, seg, coeffs):
        matrix[row, offsets[seg] : offsets[seg + 1]] += coeffs

    first, last = 0, n - 1
    for order in (0, 1, 2):  # start: position, zero velocity, zero acceleration
        put(a0, first, derivative_row(degrees[first], order, 0.0))
        select[row, 0] = 1.0 if order == 0 else 0.0
        row += 1
    for knot in range(1, n):  # interior knot between segments knot-1 and knot
        left, right = knot - 1, knot
        put(a0, left, derivative_row(degrees[left], 0, 1.0))
        select[row, knot] = 1.0
        row += 1
        put(a0, right, derivative_row(degrees[right], 0, 0.0))
        select[row, knot] = 1.0
        row += 1
        # t_left * (q_left'(1)/t_left - q_right'(0)/t_right) = 0
        put(a0, left, derivative_row(degrees[left], 1, 1.0))
        put(a1[knot - 1], right, -derivative_row(degrees[right], 1, 0.0))
        row += 1
        put(a0, left, derivative_row(degrees[left], 2, 1.0))
        put(a2[knot - 1], right, -derivative_row(degrees[right], 2, 0.0))
        row += 1
    for order in (0, 1, 2):  # end: position, zero velocity, zero acceleration
        put(a0, last, derivative_row(degrees[last], order, 1.0))
        select[row, n] = 1.0 if order == 0 else 0.0
        row += 1
    assert row == rows
    for array in (a0, a1, a2, select):
        array.setflags(write=False)
    return SplineStructure(degrees, offsets, a0, a1, a2, select)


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
    structure = condition_rows(degrees)
    if np.linalg.cond(structure.matrix(np.ones((1, len(degrees))))[0]) > 1e12:
        raise DegreeSequenceError(
            f"degree sequence {'-'.join(map(str, degrees))} counts right but its system is "
            "singular; use e.g. 4-3-3-4, 4-3-4 or 3-5-3"
        )
    return structure


def solve_coefficients(
    segment_times_s, knots_rad, degrees=DEFAULT_DEGREES, *, method: str = "auto"
) -> np.ndarray:
    """Return normalised coefficients, shape (B, n, D + 1, J), zero-padded to degree D.

    Parameters
    ----------
    segment_times_s : array_like, shape (B, n) or (n,), all > 0
    knots_rad : array_like, shape (n + 1, J), or :class:`PreparedKnots`; J joints share
        one factorisation of A.
    degrees : sequence of int, length n
    method : {"auto", "condensed", "lu"}
        ``"lu"`` solves the stacked system A(t) a = b (the reference);
        ``"condensed"`` eliminates it segment by segment down to a 2 x 2 system per
        joint (every degree must be >= 3); ``"auto"`` takes the condensed solve when
        the degrees allow it, else LU.

    Raises
    ------
    DegreeSequenceError
        For an invalid degree sequence, or ``method="condensed"`` with a degree < 3.
    ValueError
        For an unknown ``method``.
    """
    if method not in SOLVE_METHODS:
        raise ValueError(f"method must be one of {SOLVE_METHODS}, got {method!r}")
    structure = spline_structure(tuple(degrees))
    times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))
    constants = None
    if isinstance(knots_rad, PreparedKnots):
        if knots_rad.degrees != structure.degrees:
            raise ValueError(f"knots prepared for {knots_rad.degrees}, not {structure.degrees}")
        knots_rad, constants = knots_rad.knots_rad, knots_rad.constants
    knots = np.asarray(knots_rad, dtype=float)
    plan = structure.condensed
    if method == "condensed" and plan is None:
        raise DegreeSequenceError(
            f"the condensed solve needs every degree >= 3, got "
            f"{'-'.join(map(str, structure.degrees))}; use method='lu'"
        )
    if method != "lu" and plan is not None:
        return _solve_condensed(plan, times, knots, constants)
    rhs = structure.select @ knots  # (N, J)
    flat = np.linalg.solve(
        structure.matrix(times), np.broadcast_to(rhs, (times.shape[0], *rhs.shape))
    )
    return unflatten_coefficients(flat, structure)


@dataclass(frozen=True)
class _CondensedPlan:
    """Constants of the condensed solve for one degree sequence (all degrees >= 3).

    Segments ``0 .. meet - 1`` are swept forward from the start, segments
    ``n - 1 .. meet`` backward from the end (each in its reversed time u = 1 - s),
    and the two C2 states are matched at knot ``meet``. ``free_segment[i]`` and
    ``free_power[i]`` locate free coefficient i (i = 0, 1), in the direction its
    segment is swept, and ``free_to_segment`` (n, 2) is 1 where coefficient i lives;
    ``drive[k]`` (2, 2) is what each adds to segment k's normalised end derivatives;
    ``direction[k]`` is +1 forward, -1 backward; ``steps`` lists the sweep as (from
    segment, to segment, column of ``numerator``/``denominator`` giving the time ratio
    t_to / t_from); ``reverse`` (D + 1, D + 1) maps the coefficients of
    r(u) to those of q(s) = r(1 - s).
    """

    n_segments: int
    max_degree: int
    meet: int
    free_segment: np.ndarray
    free_to_segment: np.ndarray
    free_power: np.ndarray
    drive: np.ndarray
    direction: np.ndarray
    steps: tuple[tuple[int, int, int], ...]
    numerator: np.ndarray
    denominator: np.ndarray
    reverse: np.ndarray


def _condensed_plan(degrees: tuple[int, ...]) -> _CondensedPlan | None:
    if min(degrees) < 3:
        return None
    n, top = len(degrees), max(degrees)
    free = [(k, m) for k, degree in enumerate(degrees) for m in range(4, degree + 1)]
    assert len(free) == 2  # Σ(d + 1) = 4 n + 2 with every d >= 3
    (first, _), (last, _) = free
    # Each free coefficient is swept only from its own segment to the meeting knot, never
    # through the rest: a long segment after a short one scales the swept state by the
    # time ratio (squared for c2), and a free pair pushed through it loses digits in the
    # final 2 x 2 solve (1e-9 relative for 3-5-3 with ratios of 100 when swept end to end).
    meet = first + 1 if first == last else (first + last + 1) // 2
    drive = np.zeros((n, 2, 2))
    for i, (k, m) in enumerate(free):
        drive[k, :, i] = (m - 3, m * (m - 1) - 6)
    direction = np.where(np.arange(n) < meet, 1.0, -1.0)
    steps = [(k, k + 1) for k in range(meet - 1)] + [(k, k - 1) for k in range(n - 1, meet, -1)]
    # The last ratio column is rho = t_{meet-1} / t_meet, used to match the two sweeps.
    pairs = [*steps, (meet, meet - 1)] if 0 < meet < n else steps
    numerator = np.array([to for _, to in pairs], dtype=int)
    denominator = np.array([origin for origin, _ in pairs], dtype=int)
    powers = np.arange(top + 1)
    reverse = np.array(
        [[(-1.0) ** j * math.comb(m, j) if j <= m else 0.0 for m in powers] for j in powers]
    )
    free_segment = np.array([k for k, _ in free])
    free_power = np.array([m for _, m in free])
    # c3 = rise - c1 - c2 - (free coefficients of that segment): one product for both.
    free_to_segment = np.zeros((n, len(free)))
    free_to_segment[free_segment, np.arange(len(free))] = 1.0
    for array in (
        drive, direction, numerator, denominator, reverse, free_segment, free_power,
        free_to_segment,
    ):  # fmt: skip
        array.setflags(write=False)
    return _CondensedPlan(
        n_segments=n,
        max_degree=top,
        meet=meet,
        free_segment=free_segment,
        free_power=free_power,
        free_to_segment=free_to_segment,
        drive=drive,
        direction=direction,
        steps=tuple((a, b, i) for i, (a, b) in enumerate(steps)),
        numerator=numerator,
        denominator=denominator,
        reverse=reverse,
    )


def _knot_constants(plan: _CondensedPlan, knots: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return (rise (n, J), start positions (n, J), drive (n, 2, J + 2)) for these knots.

    A problem computes these once (:func:`prepare_knots`): a PSO run solves
    thousands of swarms through the same knots.
    """
    if knots.shape[0] != plan.n_segments + 1 or knots.ndim != 2:
        raise ValueError(f"knots_rad must have shape ({plan.n_segments + 1}, J), got {knots.shape}")
    meet, joints = plan.meet, knots.shape[1]
    # Rise and start position of each segment in the direction it is swept.
    rise = (knots[1:] - knots[:-1]) * plan.direction[:, None]
    start = np.concatenate([knots[:meet], knots[meet + 1 :]])
    # Columns: J particular ones (driven by the knots, free coefficients 0) then 2
    # homogeneous ones (knots 0, free coefficient i = 1), so one sweep carries the start
    # state (c1, c2) of every segment as an affine function of the free pair.
    drive = np.empty((plan.n_segments, 2, joints + 2))
    drive[:, :, :joints] = rise[:, None, :] * _END_POSITION_DRIVE
    drive[:, :, joints:] = plan.drive
    constants = (rise, start, drive)
    for array in constants:
        array.setflags(write=False)
    return constants


@dataclass(frozen=True)
class PreparedKnots:
    """Knots (n + 1, J) with the condensed solve's constants computed once.

    Pass it as ``knots_rad`` to :func:`solve_coefficients`; an explicit object
    instead of a hidden cache, so nothing global changes under threads or processes.
    """

    knots_rad: np.ndarray
    degrees: tuple[int, ...]
    constants: tuple[np.ndarray, ...] | None


def prepare_knots(knots_rad, degrees=DEFAULT_DEGREES) -> PreparedKnots:
    """Return the knots with their condensed-solve constants (None if the solve is LU)."""
    knots = np.array(knots_rad, dtype=float)
    knots.setflags(write=False)
    plan = spline_structure(tuple(degrees)).condensed
    constants = None if plan is None else _knot_constants(plan, knots)
    return PreparedKnots(knots, tuple(int(d) for d in degrees), constants)


def _solve_condensed(
    plan: _CondensedPlan, times: np.ndarray, knots: np.ndarray, constants=None
) -> np.ndarray:
    """Return (B, n, D + 1, J) coefficients by segment-wise elimination (see module doc).

    Every product of matrices goes through BLAS (``matmul``), as in the first version of
    this solve, whose bits the exchange loops and the never-miss runs were measured on:
    BLAS fuses multiply and add, so the same sums written out would round differently.
    """
    batch, n, joints, meet = times.shape[0], plan.n_segments, knots.shape[1], plan.meet
    if times.ndim != 2 or times.shape[1] != n:
        raise ValueError(f"segment_times_s must have shape (B, {n}), got {times.shape}")
    rise, start_position, drive = constants or _knot_constants(plan, knots)
    states, residual = _swept_states(plan, times, drive)
    free = _free_coefficients(residual, joints)
    # Stored powers-first, (D + 1, B, n, J), and returned as a (B, n, D + 1, J) view:
    # exact_peaks wants one contiguous row per power and then needs no copy.
    store = np.zeros((plan.max_degree + 1, batch, n, joints))
    store[0] = start_position
    # (c1, c2) of every segment: its swept state, affine in the free pair; one product
    # per batch member, of all segments' homogeneous parts (2 n, 2) with its pair (2, J).
    homogeneous = np.ascontiguousarray(states[:, :, joints:].transpose(3, 0, 1, 2))
    start = np.matmul(homogeneous.reshape(batch, 2 * n, 2), free).reshape(batch, n, 2, joints)
    start += states[:, :, :joints].transpose(3, 0, 1, 2)
    store[1:3] = start.transpose(2, 0, 1, 3)
    store[plan.free_power, :, plan.free_segment] = free.transpose(1, 0, 2)
    cubic = store[3]
    np.subtract(rise, store[1], out=cubic)
    cubic -= store[2]
    cubic -= plan.free_to_segment @ free
    if meet < n:  # the backward segments, from r(u) to q(s) = r(1 - s), in one product
        backward = store[:, :, meet:]
        shape = backward.shape
        backward[...] = (plan.reverse @ backward.reshape(shape[0], -1)).reshape(shape)
    return store.transpose(1, 2, 0, 3)


def _swept_states(plan: _CondensedPlan, times: np.ndarray, drive: np.ndarray):
    """Return the sweep's start states (n, 2, J + 2, B) and its residual (2, J + 2, B).

    The batch axis is last so that every operation is one long contiguous loop.
    """
    batch, n = times.shape
    # The next segment's (c1, c2) = (v t, a t^2 / 2) come from this one's q'(1) / t_k and
    # q''(1) / t_k^2: its normalised end derivatives scaled by (r, r^2 / 2), r = t_to / t_from.
    by_segment = times.T
    scale = np.empty((len(plan.numerator), 2, 1, batch))
    ratio = scale[:, 0, 0]
    np.divide(by_segment[plan.numerator], by_segment[plan.denominator], out=ratio)
    np.multiply(ratio, ratio, out=scale[:, 1, 0])
    scale[:, 1] *= 0.5
    drive = drive[..., None]  # (n, 2, J + 2, 1)
    states = np.zeros((n, 2, drive.shape[2], batch))
    for origin, target, column in plan.steps:
        end = _mapped(states[origin])
        end += drive[origin]
        np.multiply(end, scale[column], out=states[target])
    # Residual of the two conditions at the meeting knot, (2, J + 2, B): zero end velocity
    # and acceleration at a path end, else the same velocity and acceleration both sides:
    # q'_f(1) / t_{m-1} = -r'_b(1) / t_m and q''_f(1) / t_{m-1}^2 = r''_b(1) / t_m^2.
    meet = plan.meet
    if 0 < meet < n:
        residual = _mapped(states[meet - 1])
        residual += drive[meet - 1]
        backward = _mapped(states[meet])
        backward += drive[meet]
        backward *= scale[-1] * _MATCH_SIGN[:, :, None]
        residual += backward
    else:
        edge = n - 1 if meet == n else 0
        residual = _mapped(states[edge])
        residual += drive[edge]
    return states, residual


def _mapped(state: np.ndarray) -> np.ndarray:
    """``_STATE_MAP @ state`` for a state (2, ...), as one matrix product."""
    return (_STATE_MAP @ state.reshape(2, -1)).reshape(state.shape)


def _free_coefficients(residual: np.ndarray, joints: int) -> np.ndarray:
    """Closed-form 2 x 2 solve per batch member: free = -adj(H) E / det(H), (B, 2, J)."""
    homogeneous = residual[:, joints:].reshape(4, -1)  # h0 h1 / h2 h3, each (B,)
    det = homogeneous[0] * homogeneous[3] - homogeneous[1] * homogeneous[2]
    adjugate = (homogeneous[_ADJUGATE_ORDER] * _ADJUGATE_SIGN[:, None]).T.reshape(-1, 2, 2)
    particular = np.ascontiguousarray(residual[:, :joints].transpose(2, 0, 1))
    free = adjugate @ particular
    free /= det[:, None, None]
    return free


#: q'(1) and q''(1) of a segment per unit rise q_{k+1} - q_k, with c3 eliminated.
_END_POSITION_DRIVE = np.array([[3.0], [6.0]])
#: Turns the ratio scale (rho, rho^2 / 2) into the matching factors (rho, -rho^2) that map
#: the backward sweep's (r'(1), r''(1)) onto the forward (q'(1), q''(1)).
_MATCH_SIGN = np.array([[1.0], [-2.0]])
#: -adj([[h0, h1], [h2, h3]]) = [[-h3, h1], [h2, -h0]], flattened.
_ADJUGATE_ORDER = np.array([3, 1, 2, 0])
_ADJUGATE_SIGN = np.array([-1.0, 1.0, 1.0, -1.0])
for _array in (_END_POSITION_DRIVE, _MATCH_SIGN, _ADJUGATE_ORDER, _ADJUGATE_SIGN):
    _array.setflags(write=False)


def unflatten_coefficients(flat: np.ndarray, structure: SplineStructure) -> np.ndarray:
    """Return (B, n, D + 1, J) padded coefficients from the stacked (B, N, J) vector."""
    batch, _, joints = flat.shape
    out = np.zeros((batch, structure.n_segments, structure.max_degree + 1, joints))
    for k, degree in enumerate(structure.degrees):
        out[:, k, : degree + 1] = flat[:, structure.offsets[k] : structure.offsets[k + 1]]
    return out


def build_coefficient_function(degrees=DEFAULT_DEGREES, n_joints: int = 3):
    """Return ``spline_coefficients(segment_times_s[n], knots_rad[n+1, J]) -> coefficients[N, J]``.

    The stacked normalised coefficients (segment k at rows offsets[k]:offsets[k+1],
    lowest power first): the root of :func:`symbolic_condition_residual`, the same
    conditions the segment-time NLP imposes as equality rows.
    """
    import casadi as ca  # deferred: importing the trajectory maths must not load CasADi

    structure = spline_structure(tuple(degrees))
    n = structure.n_segments
    times = ca.SX.sym("segment_times_s", n)
    knots = ca.SX.sym("knots_rad", n + 1, n_joints)
    matrix = symbolic_condition_matrix(structure, times)
    coefficients = ca.solve(matrix, ca.DM(structure.select) @ knots)
    return ca.Function(
        "spline_coefficients",
        [times, knots],
        [coefficients],
        ["segment_times_s", "knots_rad"],
        ["coefficients"],
    )


def symbolic_condition_matrix(structure: SplineStructure, times):
    """Return the condition matrix as a CasADi expression, polynomial in the (n,) times.

    Row for row the A(t) of the NumPy solve, except that each continuity row at knot k
    is multiplied by t_{k+1} (velocity) or t_{k+1}^2 (acceleration):

        t_{k+1} p_k'(1) - t_k p_{k+1}'(0) = 0,   t_{k+1}^2 p_k''(1) - t_k^2 p_{k+1}''(0) = 0.

    Scaling a row does not change the solution, and without the ratios t_k / t_{k+1}
    every entry is a polynomial, which keeps an NLP's derivatives cheap and smooth.
    """
    import casadi as ca

    matrix = ca.SX(ca.DM(structure.a0))
    for k in range(structure.n_segments - 1):
        for power, part in ((1, structure.a1[k]), (2, structure.a2[k])):
            for row in np.flatnonzero(np.any(part != 0.0, axis=1)):
                matrix[row, :] = times[k + 1] ** power * ca.DM(
                    structure.a0[row : row + 1, :]
                ) + times[k] ** power * ca.DM(part[row : row + 1, :])
    return matrix


def symbolic_condition_residual(structure: SplineStructure, times, coefficients, knots):
    """Return M(t) C - S q_knots, (N, J): zero exactly when C are the spline's coefficients.

    ``M`` is :func:`symbolic_condition_matrix`; ``coefficients`` (N, J) and ``knots``
    (n + 1, J) may be symbolic or numeric.
    """
    import casadi as ca

    matrix = symbolic_condition_matrix(structure, times)
    return matrix @ coefficients - ca.DM(structure.select) @ knots
