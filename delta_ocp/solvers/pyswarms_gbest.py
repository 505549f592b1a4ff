"""PySwarms' ``GlobalBestPSO`` on the segment-time problem, as a registry entry.

The paper's budget (20 particles × 200 iterations) with the linearly decreasing inertia
of Shi and Eberhart (w 0.9 -> 0.4, PySwarms' ``lin_variation``), constant c1 = c2 = 2,
on the project's vectorised exact objective. Penalty: the paper's death penalty by
default (an infeasible particle scores ``infeasible_fitness_s``, like the project's
PSO), or ``penalty = "exact"``: total + rho · violation with rho = 10 n t_max (see
:mod:`.cma_es` for why that is exact). PySwarms draws from NumPy's global generator
only, so the run seeds it and restores its state afterwards.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np

from ..problem import SegmentTimeProblem
from ..result import RawSolution
from ._peers import CountedEvaluation, check_choice, segment_time_answer
from .options import check_int, check_real
from .registry import SolverSpec

__all__ = ["SPEC", "PySwarmsOptions"]


@dataclass(frozen=True)
class PySwarmsOptions:
    """Options of the PySwarms run.

    Attributes
    ----------
    n_particles, n_iterations : int, the budget (paper: 20 × 200)
    w_start : float, inertia at the first iteration; it falls linearly to 0.4, the end
        value PySwarms 1.3's ``lin_variation`` fixes (it does not pass an end value on)
    c1, c2 : float, cognitive and social factors (constant)
    penalty : str, "death" (infeasible -> infeasible_fitness_s) or "exact"
    infeasible_fitness_s : float, the death-penalty fitness
    bound_handling : str, PySwarms' bh_strategy
    """

    n_particles: int = 20
    n_iterations: int = 200
    w_start: float = 0.9
    c1: float = 2.0
    c2: float = 2.0
    penalty: str = "death"
    infeasible_fitness_s: float = 1e6
    bound_handling: str = "nearest"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "n_particles",
            check_int("n_particles", self.n_particles, minimum=2, maximum=100_000),
        )
        set_(
            self,
            "n_iterations",
            check_int("n_iterations", self.n_iterations, minimum=1, maximum=1_000_000),
        )
        set_(self, "w_start", check_real("w_start", self.w_start, minimum=0.0, maximum=2.0))
        for name in ("c1", "c2"):
            set_(self, name, check_real(name, getattr(self, name), minimum=0.0, maximum=10.0))
        check_choice("penalty", self.penalty, ("death", "exact"))
        set_(
            self,
            "infeasible_fitness_s",
            check_real("infeasible_fitness_s", self.infeasible_fitness_s, minimum=1.0),
        )
        check_choice(
            "bound_handling",
            self.bound_handling,
            ("nearest", "random", "shrink", "reflective", "intermediate", "periodic"),
        )


def _cost(counted: CountedEvaluation, options: PySwarmsOptions, rho_s: float):
    def cost(times_s: np.ndarray) -> np.ndarray:
        total, violation = counted(times_s)
        if options.penalty == "death":
            return np.where(violation > 0.0, options.infeasible_fitness_s, total)
        return total + rho_s * violation

    return cost


def solve(problem: SegmentTimeProblem, options: PySwarmsOptions, seed: int) -> RawSolution:
    """Run GlobalBestPSO with linearly decreasing inertia."""
    import pyswarms

    logging.getLogger("pyswarms").setLevel(logging.ERROR)  # it logs every run at INFO
    counted = CountedEvaluation(problem)
    rho_s = 10.0 * float(np.sum(problem.upper_bounds_s))
    state = np.random.get_state()  # noqa: NPY002 -- restored below
    np.random.seed(seed)  # noqa: NPY002 -- PySwarms draws from NumPy's global generator only
    try:
        optimizer = pyswarms.single.GlobalBestPSO(
            n_particles=options.n_particles,
            dimensions=problem.n_segments,
            options={"c1": options.c1, "c2": options.c2, "w": options.w_start},
            bounds=(problem.lower_bounds_s, problem.upper_bounds_s),
            bh_strategy=options.bound_handling,
            oh_strategy={"w": "lin_variation"},
        )
        _, final = optimizer.optimize(
            _cost(counted, options, rho_s), iters=options.n_iterations, verbose=False
        )
    finally:
        np.random.set_state(state)  # noqa: NPY002
    info = {
        "options": asdict(options),
        "penalty_rho_s": rho_s if options.penalty == "exact" else None,
    }
    return segment_time_answer(problem, counted, final, nit=options.n_iterations, info=info)


SPEC = SolverSpec(
    name="pyswarms",
    label="PySwarms GlobalBestPSO, w 0.9->0.4",
    options_type=PySwarmsOptions,
    solve=solve,
    requires=("pyswarms",),
    extra="peers",
    aliases={"particles": "n_particles", "iterations": "n_iterations"},
    convergence_key="best_feasible_total_s",
)
