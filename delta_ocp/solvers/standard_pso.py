"""The standard PSO baseline (constant Clerc-Kennedy coefficients), as a registry entry."""

from functools import partial

import pso

from .registry import SolverSpec
from .swarm import PSO_ALIASES, solve_swarm

SPEC = SolverSpec(
    name="standard_pso",
    label="standard PSO",
    options_type=pso.PSOOptions,
    solve=partial(solve_swarm, variant="standard"),
    aliases=PSO_ALIASES,
    convergence_key="best_fitness",
)
