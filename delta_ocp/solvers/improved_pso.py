"""The paper's improved PSO (time-varying inertia and learning factors), as a registry entry."""

from functools import partial

import pso

from .registry import SolverSpec
from .swarm import PSO_ALIASES, solve_swarm

SPEC = SolverSpec(
    name="improved_pso",
    label="improved PSO (paper)",
    options_type=pso.PSOOptions,
    solve=partial(solve_swarm, variant="improved"),
    aliases=PSO_ALIASES,
    convergence_key="best_fitness",
)
