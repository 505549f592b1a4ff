"""Objective evaluation and constraint handling.

The objective maps a ``(B, d)`` array of positions to either

* an array ``f`` of shape ``(B,)`` (unconstrained), or
* a tuple ``(f, violation)`` of two ``(B,)`` arrays, ``violation >= 0`` and zero meaning
  feasible (within ``feasibility_tol``).

A non-finite ``f`` or a NaN ``violation`` is taken as a failed evaluation: the particle
gets ``f = +inf`` and ``violation = +inf`` (worst possible under both rules) instead of
crashing a long run, e.g. on an unreachable robot pose.

Constraint handling decides which of two ``(f, violation)`` pairs is *better*:

``"death_penalty"`` (default, the paper's Step 4)
    Infeasible particles get the constant handled fitness ``infeasible_fitness``
    (default ``1e6``); particles are compared by handled fitness only. When no particle
    is feasible every comparison is a tie, so the bests never move and the swarm gets no
    guidance towards the feasible set. ``infeasible_fitness`` must exceed every feasible
    objective value for the rule to make sense.
``"graded"`` (improvement)
    Deb's feasibility-first rules (Deb 2000, CMAME 186:311), implemented exactly as a
    lexicographic comparison of ``(violation, f)``: feasible beats infeasible; between
    feasible points the smaller ``f`` wins; between infeasible points the smaller
    violation wins. There is no penalty weight to tune and, unlike a penalty
    ``f + rho * violation``, a slightly infeasible point can never beat a feasible one.
    Because the smaller violation wins, the bests are attracted towards feasibility
    even when no particle is feasible. The handled fitness reported for a particle is
    its raw ``f``. Equivalently, this is the violation-proportional graded penalty
    ``C + violation`` for infeasible particles (``f`` for feasible ones) with ``C`` above
    every feasible ``f``: the same comparisons, with no weight to choose.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pso._validation import check_choice, check_real

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

Objective = Callable[[FloatArray], ArrayLike | tuple[ArrayLike, ArrayLike]]
"""Vectorised objective: positions ``(B, d)`` -> ``f (B,)`` or ``(f (B,), violation (B,))``."""

ConstraintHandling = Literal["death_penalty", "graded"]
"""See the module docstring of :mod:`pso.constraints`."""

CONSTRAINT_HANDLINGS: tuple[str, ...] = get_args(ConstraintHandling)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Raw objective output for one swarm, after shape checks and sanitising.

    Parameters
    ----------
    fitness : ndarray, shape (B,)
        Objective values; ``+inf`` where the evaluation failed.
    violation : ndarray, shape (B,)
        Constraint violation ``>= 0`` (all zeros for an unconstrained objective);
        ``+inf`` where the evaluation failed.
    """

    fitness: FloatArray
    violation: FloatArray


def evaluate(objective: Objective, position: FloatArray) -> Evaluation:
    """Call the vectorised objective once on the whole swarm and check its output.

    Parameters
    ----------
    objective : callable
        See :data:`Objective`.
    position : ndarray, shape (B, d)
        Positions to evaluate. The objective receives a writable copy, so it may
        scribble on its input without corrupting the swarm state.

    Returns
    -------
    Evaluation

    Raises
    ------
    ValueError
        If ``f`` or ``violation`` does not have shape ``(B,)``, or a violation is < 0.
    """
    n = position.shape[0]
    out = objective(np.array(position, dtype=np.float64))
    if isinstance(out, tuple):
        if len(out) != 2:
            raise ValueError(
                f"objective must return f or a tuple (f, violation), got a tuple of length "
                f"{len(out)}"
            )
        raw_f, raw_v = out
    else:
        raw_f, raw_v = out, None
    f = _as_vector("objective value f", raw_f, n)
    failed = ~np.isfinite(f)
    if raw_v is None:
        v = np.zeros(n)
    else:
        v = _as_vector("objective violation", raw_v, n)
        negative = v < 0.0
        if negative.any():
            i = int(np.flatnonzero(negative)[0])
            raise ValueError(
                f"objective violation must be >= 0 (0 = feasible), "
                f"got {float(v[i])!r} at particle {i}"
            )
        failed |= np.isnan(v)
    if failed.any():  # rare: skip the two masked writes on the common path
        f[failed] = np.inf
        v[failed] = np.inf
    return Evaluation(fitness=f, violation=v)


def _as_vector(what: str, value: ArrayLike, n: int) -> FloatArray:
    try:
        arr = np.array(value, dtype=np.float64)  # copy: we sanitise in place below
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a float array of shape ({n},), got {value!r}") from exc
    if arr.shape != (n,):
        raise ValueError(f"{what} must have shape ({n},) for {n} particles, got {arr.shape}")
    return arr


@dataclass(frozen=True)
class ConstraintRule:
    """How ``(fitness, violation)`` pairs are compared; see :mod:`pso.constraints`.

    Parameters
    ----------
    constraint_handling : {"death_penalty", "graded"}, default "death_penalty"
    infeasible_fitness : float, default 1e6
        Handled fitness of an infeasible particle under ``"death_penalty"`` (unused by
        ``"graded"``).
    feasibility_tol : float, default 0.0
        A particle is feasible when ``violation <= feasibility_tol``.
    """

    constraint_handling: ConstraintHandling = "death_penalty"
    infeasible_fitness: float = 1e6
    feasibility_tol: float = 0.0

    def __post_init__(self) -> None:
        check_choice("constraint_handling", self.constraint_handling, CONSTRAINT_HANDLINGS)
        object.__setattr__(
            self, "infeasible_fitness", check_real("infeasible_fitness", self.infeasible_fitness)
        )
        object.__setattr__(
            self,
            "feasibility_tol",
            check_real("feasibility_tol", self.feasibility_tol, minimum=0.0),
        )

    def feasible(self, violation: ArrayLike) -> BoolArray:
        """Feasibility mask ``violation <= feasibility_tol``, same shape as ``violation``."""
        return np.asarray(violation, dtype=np.float64) <= self.feasibility_tol

    def handled_fitness(self, fitness: ArrayLike, violation: ArrayLike) -> FloatArray:
        """Fitness as seen by the comparison (second key), same shape as ``fitness``.

        ``"death_penalty"``: ``f`` if feasible else ``infeasible_fitness``.
        ``"graded"``: ``f`` (the violation is compared first, see :meth:`rank_violation`).
        """
        f = np.asarray(fitness, dtype=np.float64)
        if self.constraint_handling == "death_penalty":
            return np.where(self.feasible(violation), f, self.infeasible_fitness)
        return f

    def rank_violation(self, violation: ArrayLike) -> FloatArray:
        """Violation as seen by the comparison (first key).

        ``"death_penalty"``: all zeros (the violation only enters through the fitness).
        ``"graded"``: the violation, with values within tolerance snapped to 0 so that all
        feasible points tie on the first key and are ranked by fitness.
        """
        v = np.asarray(violation, dtype=np.float64)
        if self.constraint_handling == "death_penalty":
            return np.zeros(v.shape)
        return np.where(self.feasible(v), 0.0, v)

    def sort_key(self, fitness: float, violation: float) -> tuple[float, float]:
        """Comparison key ``(rank_violation, handled_fitness)`` of one pair, as floats.

        ``sort_key(a) < sort_key(b)`` (tuple order) is :meth:`is_better` for one pair of
        non-NaN values, without NumPy's per-call overhead on scalars.
        """
        f, v = float(fitness), float(violation)
        feasible = v <= self.feasibility_tol
        if self.constraint_handling == "death_penalty":
            return (0.0, f if feasible else self.infeasible_fitness)
        return (0.0 if feasible else v, f)

    def is_better(
        self,
        fitness: ArrayLike,
        violation: ArrayLike,
        reference_fitness: ArrayLike,
        reference_violation: ArrayLike,
    ) -> BoolArray:
        """Elementwise: is ``(fitness, violation)`` strictly better than the reference?

        Strict, so ties keep the reference (a personal best only moves on improvement).
        """
        s_new = self.handled_fitness(fitness, violation)
        s_old = self.handled_fitness(reference_fitness, reference_violation)
        if self.constraint_handling == "death_penalty":
            # The first key is identically zero under the death penalty: only s decides.
            return s_new < s_old
        p_new = self.rank_violation(violation)
        p_old = self.rank_violation(reference_violation)
        return (p_new < p_old) | ((p_new == p_old) & (s_new < s_old))

    def argbest(self, fitness: ArrayLike, violation: ArrayLike) -> int:
        """Index of the best of ``B`` pairs; the lowest index wins ties."""
        f = np.asarray(fitness, dtype=np.float64)
        return int(self.argbest_rows(f[None], np.asarray(violation, dtype=np.float64)[None])[0])

    def argbest_rows(self, fitness: ArrayLike, violation: ArrayLike) -> NDArray[np.intp]:
        """Index of the best pair in each row of ``(S, B)`` arrays, shape (S,); lowest on ties."""
        handled = self.handled_fitness(fitness, violation)
        if self.constraint_handling == "death_penalty" and not np.isnan(handled).any():
            return handled.argmin(axis=-1)  # the first minimum, i.e. the lowest index on ties
        # lexsort sorts by the last key first and is stable, hence the lowest index on ties;
        # unlike argmin it sorts a NaN last.
        order = np.lexsort((handled, self.rank_violation(violation)), axis=-1)
        return order[..., 0]
