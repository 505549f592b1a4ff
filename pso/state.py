"""Immutable snapshot of a swarm between two iterations."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SwarmState:
    """Everything the PSO update needs, for ``B`` particles in ``d`` dimensions.

    All arrays are read-only float64 arrays that alias no caller's buffer, so a state can
    be kept (e.g. by a callback) without later iterations mutating it. Constructing a state
    copies and validates every field; the operators of :mod:`pso.operators` and
    :func:`pso.minimize` derive new states from a valid one through an unchecked private
    path (``_evolve``), because what they compute is valid by construction and re-checking
    it every iteration was most of the loop's cost. Fitness values here are the *raw*
    objective values; the constraint rule (:class:`pso.constraints.ConstraintRule`) turns
    ``(fitness, violation)`` into the comparison used for the best updates.

    Parameters
    ----------
    position, velocity : array_like, shape (B, d)
        Current particle positions and the velocities that produced them. Finite.
    fitness : array_like, shape (B,)
        Raw objective value at ``position``; ``+inf`` marks a failed evaluation.
    violation : array_like, shape (B,)
        Constraint violation at ``position``; ``>= 0``, zero meaning feasible, ``+inf``
        for a failed evaluation.
    best_position : array_like, shape (B, d)
        Personal best position of each particle.
    best_fitness, best_violation : array_like, shape (B,)
        Raw fitness and violation at ``best_position``.
    global_best_position : array_like, shape (d,)
        Best personal best of the swarm.
    global_best_fitness, global_best_violation : float
        Raw fitness and violation at ``global_best_position``.
    """

    position: FloatArray
    velocity: FloatArray
    fitness: FloatArray
    violation: FloatArray
    best_position: FloatArray
    best_fitness: FloatArray
    best_violation: FloatArray
    global_best_position: FloatArray
    global_best_fitness: float
    global_best_violation: float

    def __post_init__(self) -> None:
        position = _frozen("position", self.position, ndim=2)
        if position.shape[0] < 1 or position.shape[1] < 1:
            raise ValueError(f"position must have shape (B >= 1, d >= 1), got {position.shape}")
        n, d = position.shape
        matrices = {"position": position}
        for name in ("velocity", "best_position"):
            matrices[name] = _frozen(name, getattr(self, name), shape=(n, d))
        vectors = {}
        for name in ("fitness", "violation", "best_fitness", "best_violation"):
            vectors[name] = _frozen(name, getattr(self, name), shape=(n,))
        global_best_position = _frozen("global_best_position", self.global_best_position, (d,))

        for name, arr in {**matrices, "global_best_position": global_best_position}.items():
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite")
        for name in ("fitness", "best_fitness"):
            if np.any(np.isnan(vectors[name])):
                raise ValueError(f"{name} must not contain NaN")
        for name in ("violation", "best_violation"):
            # ~(v >= 0) also catches NaN.
            if np.any(~(vectors[name] >= 0.0)):
                raise ValueError(f"{name} must be >= 0 (NaN not allowed)")
        gbf = float(self.global_best_fitness)
        gbv = float(self.global_best_violation)
        if np.isnan(gbf):
            raise ValueError(f"global_best_fitness must not be NaN, got {gbf}")
        if not gbv >= 0.0:
            raise ValueError(f"global_best_violation must be >= 0, got {gbv}")

        for name, arr in {**matrices, **vectors}.items():
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "global_best_position", global_best_position)
        object.__setattr__(self, "global_best_fitness", gbf)
        object.__setattr__(self, "global_best_violation", gbv)

    def _evolve(self, **changes: object) -> "SwarmState":
        """Return a copy of this state with ``changes`` applied, *without* validation.

        Private fast path of the operators (``dataclasses.replace`` re-copies and
        re-validates all ten fields). The caller guarantees that each changed value is
        valid (shape, finiteness, sign, as checked by ``__post_init__``), that arrays are
        float64 and owned by nobody else (they are made read-only here, not copied), and
        that the scalar fields are Python floats.
        """
        for value in changes.values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        new = object.__new__(SwarmState)
        # Frozen dataclasses only block __setattr__; filling __dict__ skips __post_init__.
        fields = new.__dict__
        fields.update(self.__dict__)
        fields.update(changes)
        return new

    @property
    def n_particles(self) -> int:
        """Swarm size ``B``."""
        return int(self.position.shape[0])

    @property
    def dimension(self) -> int:
        """Number of decision variables ``d``."""
        return int(self.position.shape[1])


def _frozen(
    name: str,
    value: ArrayLike,
    shape: tuple[int, ...] | None = None,
    *,
    ndim: int | None = None,
) -> FloatArray:
    arr = np.array(value, dtype=np.float64)  # copy: the state must not alias live buffers
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr
