"""SciPy's differential evolution on the segment-time problem, as a registry entry.

Same problem and budget as the paper's PSO: the box of segment times, minimise the
total time, 20 individuals × 200 generations = 4,000 evaluations (``popsize`` is SciPy's
multiplier of the dimension, so 5 × 4 segments = 20). Constraint handling is SciPy's
own: a ``NonlinearConstraint`` ``violation <= 0`` on the exact checker's violation
(rates and joint range), vectorised through ``problem.evaluate``; SciPy then ranks by
feasibility first (Lampinen's rule). ``tol = atol = 0`` so SciPy never stops on its
population spread (with the default tol it stops early at an infeasible population),
and ``polish = False`` so the budget is the stated one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import NonlinearConstraint
from scipy.optimize import differential_evolution as scipy_de

from ..problem import SegmentTimeProblem
from ..result import RawSolution
from ._peers import CountedEvaluation, check_choice, segment_time_answer
from .options import check_bool, check_int, check_real
from .registry import SolverSpec

__all__ = ["SPEC", "DEOptions"]


@dataclass(frozen=True)
class DEOptions:
    """Options of :func:`scipy.optimize.differential_evolution` (defaults: the PSO's budget).

    Attributes
    ----------
    population_size : int, individuals (SciPy's popsize = this / n, rounded up)
    n_generations : int, generations after the initial population (maxiter = this - 1)
    strategy : str, SciPy's mutation strategy
    mutation : float, differential weight F
    recombination : float, crossover probability CR
    init : str, "latinhypercube" | "sobol" | "halton" | "random"
    tol : float, SciPy's relative stopping tolerance (0: run the whole budget)
    polish : bool, polish with trust-constr afterwards (extra evaluations)
    """

    population_size: int = 20
    n_generations: int = 200
    strategy: str = "best1bin"
    mutation: float = 0.7
    recombination: float = 0.9
    init: str = "latinhypercube"
    tol: float = 0.0
    polish: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "population_size",
            check_int("population_size", self.population_size, minimum=5, maximum=10_000),
        )
        set_(
            self,
            "n_generations",
            check_int("n_generations", self.n_generations, minimum=1, maximum=100_000),
        )
        check_choice(
            "strategy",
            self.strategy,
            ("best1bin", "rand1bin", "currenttobest1bin", "best2bin", "rand2bin", "randtobest1bin"),
        )
        set_(self, "mutation", check_real("mutation", self.mutation, minimum=0.0, maximum=2.0))
        set_(
            self,
            "recombination",
            check_real("recombination", self.recombination, minimum=0.0, maximum=1.0),
        )
        check_choice("init", self.init, ("latinhypercube", "sobol", "halton", "random"))
        set_(self, "tol", check_real("tol", self.tol, minimum=0.0, maximum=1.0))
        set_(self, "polish", check_bool("polish", self.polish))


def solve(problem: SegmentTimeProblem, options: DEOptions, seed: int) -> RawSolution:
    """Run SciPy's DE with the exact violation as a NonlinearConstraint."""
    counted = CountedEvaluation(problem)
    n = problem.n_segments

    def total_time_s(x):  # x (n, S) when vectorised, (n,) when polishing
        return np.sum(x, axis=0)

    def violation(x):  # SciPy passes (n, S) and wants (1, S); or (n,) -> (1,)
        _, excess = counted(np.asarray(x).T)
        return excess[None, :] if np.ndim(x) == 2 else excess

    popsize = -(-options.population_size // n)  # ceil: SciPy multiplies by n
    run = scipy_de(
        total_time_s,
        list(zip(problem.lower_bounds_s, problem.upper_bounds_s, strict=True)),
        strategy=options.strategy,
        maxiter=options.n_generations - 1,
        popsize=popsize,
        tol=options.tol,
        atol=0.0,
        mutation=options.mutation,
        recombination=options.recombination,
        rng=np.random.default_rng(seed),
        polish=options.polish,
        init=options.init,
        updating="deferred",
        vectorized=True,
        constraints=NonlinearConstraint(violation, -np.inf, 0.0),
    )
    info = {
        "options": asdict(options),
        "scipy_message": str(run.message),
        "population": popsize * n,
        "constraint": "NonlinearConstraint(violation <= 0)",
    }
    return segment_time_answer(problem, counted, run.x, nit=int(run.nit), info=info)


SPEC = SolverSpec(
    name="differential_evolution",
    label="SciPy DE, NonlinearConstraint",
    options_type=DEOptions,
    solve=solve,
    aliases={"popsize": "population_size", "generations": "n_generations"},
    convergence_key="best_feasible_total_s",
)
