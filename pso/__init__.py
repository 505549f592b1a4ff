"""Generic box-bounded particle swarm optimisation of vectorised objectives.

Structure (after PySwarms, without global state): an immutable swarm record
(:class:`SwarmState`), pure operators (:mod:`pso.operators`), coefficient schedules
(:mod:`pso.schedules`), constraint handling (:mod:`pso.constraints`) and one thin loop
(:func:`minimize`) shared by the improved PSO of Liu et al. (2020) and the standard
constriction PSO; :func:`minimize_seeds` runs several seeds of it in lockstep, one
objective call per iteration for all of them.

Example
-------
>>> import numpy as np, pso
>>> res = pso.minimize(lambda x: np.sum((x - 0.3) ** 2, axis=1), [0, 0], [1, 1], seed=1)
>>> bool(np.allclose(res.x, 0.3, atol=1e-3))
True
"""

import logging

from pso.bounds import BoundHandling, Box
from pso.constraints import ConstraintHandling, ConstraintRule, Evaluation, Objective, evaluate
from pso.lockstep import LockstepCallback, minimize_seeds
from pso.operators import (
    Move,
    compute_position,
    compute_velocity,
    init_swarm,
    sample_positions,
    sample_velocities,
    update_global_best,
    update_personal_best,
    velocity_limit,
)
from pso.optimizer import Callback, PSOOptions, PSOResult, Variant, minimize
from pso.schedules import (
    Coefficients,
    ConstantSchedule,
    ImprovedSchedule,
    Schedule,
    coefficient_sequence,
    linear_inertia,
    sine_squared_cognitive,
    sine_squared_social,
)
from pso.state import SwarmState

# Library code never configures logging; the application decides where records go.
logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "BoundHandling",
    "Box",
    "Callback",
    "Coefficients",
    "ConstantSchedule",
    "ConstraintHandling",
    "ConstraintRule",
    "Evaluation",
    "ImprovedSchedule",
    "LockstepCallback",
    "Move",
    "Objective",
    "PSOOptions",
    "PSOResult",
    "Schedule",
    "SwarmState",
    "Variant",
    "coefficient_sequence",
    "compute_position",
    "compute_velocity",
    "evaluate",
    "init_swarm",
    "linear_inertia",
    "minimize",
    "minimize_seeds",
    "sample_positions",
    "sample_velocities",
    "sine_squared_cognitive",
    "sine_squared_social",
    "update_global_best",
    "update_personal_best",
    "velocity_limit",
]
