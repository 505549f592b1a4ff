"""CMA-ES (the ``cma`` package) on the segment-time problem with an exact penalty.

Search space: u in [0, 1]^n with t = lower + u (upper - lower), so one step size fits
every segment; ``cma`` handles the box itself (``bounds``). Fitness: total time +
rho · violation, an exact (L1) penalty. Why exact: slowing a motion by lambda = 1 + e
removes a velocity excess e at the cost of T · e seconds (half that for acceleration,
a third for jerk), so any rho above the longest possible total time n · t_max makes the
constrained optimum the penalised one; the default is 10 n t_max. The budget is the
PSO's 4,000 evaluations (``max_evaluations``); the population is CMA's default
(4 + 3 ln n) unless set. Seeded through ``cma``'s own ``seed`` option (seed + 1, since
``cma`` reads 0 as "draw from the clock"). The answer is the best point the exact
checker passed among all evaluated.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..problem import SegmentTimeProblem
from ..result import RawSolution
from ._peers import CountedEvaluation, segment_time_answer
from .options import check_int, check_real
from .registry import SolverSpec

__all__ = ["SPEC", "CMAOptions"]


@dataclass(frozen=True)
class CMAOptions:
    """Options of the CMA-ES run.

    Attributes
    ----------
    max_evaluations : int, the evaluation budget (PSO: 20 × 200)
    population_size : int, 0 = CMA's default 4 + floor(3 ln n)
    sigma0 : float, initial step size in the unit box
    penalty_factor : float, rho = penalty_factor · n · t_max (s per unit of violation)
    """

    max_evaluations: int = 4000
    population_size: int = 0
    sigma0: float = 0.3
    penalty_factor: float = 10.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "max_evaluations",
            check_int("max_evaluations", self.max_evaluations, minimum=10, maximum=10_000_000),
        )
        set_(
            self,
            "population_size",
            check_int("population_size", self.population_size, minimum=0, maximum=10_000),
        )
        if self.population_size == 1:
            raise ValueError("population_size must be 0 (default) or >= 2, got 1")
        set_(self, "sigma0", check_real("sigma0", self.sigma0, minimum=1e-6, maximum=1.0))
        set_(
            self,
            "penalty_factor",
            check_real("penalty_factor", self.penalty_factor, minimum=1.0, maximum=1e9),
        )


def solve(problem: SegmentTimeProblem, options: CMAOptions, seed: int) -> RawSolution:
    """Run CMA-ES (ask/tell, one batched exact evaluation per generation)."""
    import cma

    counted = CountedEvaluation(problem)
    lower, upper = problem.lower_bounds_s, problem.upper_bounds_s
    rho_s = options.penalty_factor * float(np.sum(upper))
    start = np.random.default_rng(seed).uniform(0.0, 1.0, problem.n_segments)
    settings = {
        "bounds": [0.0, 1.0],
        "maxfevals": options.max_evaluations,
        "seed": seed + 1,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
    }
    if options.population_size:
        settings["popsize"] = options.population_size
    strategy = cma.CMAEvolutionStrategy(start, options.sigma0, settings)
    while not strategy.stop():
        unit = np.array(strategy.ask())
        total, violation = counted(lower + unit * (upper - lower))
        strategy.tell(list(unit), list(total + rho_s * violation))
    final = lower + np.asarray(strategy.result.xbest) * (upper - lower)
    info = {
        "options": asdict(options),
        "penalty_rho_s": rho_s,
        "cma_stop": {k: str(v) for k, v in strategy.stop().items()},
        "population": int(strategy.popsize),
    }
    return segment_time_answer(problem, counted, final, nit=int(strategy.countiter), info=info)


SPEC = SolverSpec(
    name="cma_es",
    label="CMA-ES, exact penalty",
    options_type=CMAOptions,
    solve=solve,
    requires=("cma",),
    extra="peers",
    convergence_key="best_feasible_total_s",
)
