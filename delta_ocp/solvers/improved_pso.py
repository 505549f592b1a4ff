"""The paper's improved PSO (time-varying inertia and learning factors), as a registry entry."""

from .swarm import swarm_spec

SPEC = swarm_spec("improved_pso", "improved PSO (paper)", variant="improved")
