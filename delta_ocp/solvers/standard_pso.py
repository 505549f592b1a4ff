"""The standard PSO baseline (constant Clerc-Kennedy coefficients), as a registry entry."""

from .swarm import swarm_spec

SPEC = swarm_spec("standard_pso", "standard PSO", variant="standard")
