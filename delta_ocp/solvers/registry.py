"""The solver registry: every solver by name, and the one place results are certified.

A solver is one module that defines ``SPEC = SolverSpec(...)``: its name, display
label, a frozen validated ``Options`` dataclass, the optional packages it needs
(and the extra that installs them) and ``solve(problem, options, seed) ->
RawSolution``. Adding a solver is that module plus one line in
:data:`BUILTIN_SOLVERS` (or a call to :func:`register` at run time).

A solver cannot declare its own success: :func:`solve` certifies the motion the
solver returns with :func:`delta_ocp.check.certificate.certify` and builds the
:class:`~delta_ocp.result.OptimizationResult` from that certificate.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import DeltaOCPError
from ..problem import SegmentTimeProblem
from ..result import OptimizationResult, RawSolution, SolverStatus
from .options import build_options

__all__ = [
    "BUILTIN_SOLVERS",
    "SolverSpec",
    "SolverUnavailableError",
    "available_options",
    "register",
    "registered_names",
    "solve",
    "solve_seeds",
    "solver_spec",
]

#: Solver name -> module defining its ``SPEC``, in the order tables list them.
BUILTIN_SOLVERS: dict[str, str] = {
    "improved_pso": "delta_ocp.solvers.improved_pso",
    "standard_pso": "delta_ocp.solvers.standard_pso",
    "ipopt": "delta_ocp.solvers.ipopt",
    # the same problem and starts in the segment times alone (peak_sqp/)
    "sqp": "delta_ocp.solvers.sqp",
    # both of the above from the same starts, the lower certified answer kept
    "sqp_ipopt": "delta_ocp.solvers.sqp_ipopt",
    # free coefficients, a free via point, clearance (segment_nlp/extended.py)
    "ipopt_free": "delta_ocp.solvers.ipopt_free",
    # the free-time optimal control bound (same key points, no spline family)
    "ocp": "delta_ocp.solvers.ocp",
    # peers (docs: each module's docstring), certified by the same certificate
    "differential_evolution": "delta_ocp.solvers.differential_evolution",
    "cma_es": "delta_ocp.solvers.cma_es",
    "pyswarms": "delta_ocp.solvers.pyswarms_gbest",
    "toppra": "delta_ocp.solvers.toppra_retime",
    "ruckig": "delta_ocp.solvers.ruckig_stops",
}


class SolverUnavailableError(DeltaOCPError):
    """A registered solver whose optional dependency is not installed."""


@dataclass(frozen=True)
class SolverSpec:
    """What the registry knows of one solver.

    Attributes
    ----------
    name : str, the registry name (``[solvers.<name>]`` in a config)
    label : str, for tables and plots
    options_type : type, a frozen dataclass validating itself in ``__post_init__``
    solve : callable ``(problem, options, seed) -> RawSolution``
    requires : tuple of str, importable modules the solver needs
    extra : str or None, the pip extra installing them (``pip install "delta-ocp[extra]"``)
    aliases : dict, config spellings of option names (e.g. ``particles`` -> ``n_particles``)
    convergence_key : str or None, the history key holding best-so-far per iteration
    solve_seeds : callable ``(problem, options, seeds) -> list[RawSolution]`` or None, a
        joint run of several seeds whose answers equal ``solve``'s seed by seed (the swarms)
    """

    name: str
    label: str
    options_type: type
    solve: Callable[[SegmentTimeProblem, object, int], RawSolution]
    requires: tuple[str, ...] = ()
    extra: str | None = None
    aliases: dict[str, str] = field(default_factory=dict)
    convergence_key: str | None = None
    solve_seeds: Callable[[SegmentTimeProblem, object, list[int]], list[RawSolution]] | None = None

    def options(self, values=None):
        """Return validated options from a mapping, an ``options_type`` or None."""
        return build_options(self.options_type, values, solver=self.name, aliases=self.aliases)

    def missing_dependency(self) -> str | None:
        """Return a one-line install hint if a required module is missing, else None."""
        missing = [m for m in self.requires if importlib.util.find_spec(m) is None]
        if not missing:
            return None
        how = f'pip install "delta-ocp[{self.extra}]"' if self.extra else "install it"
        return f"solver {self.name} needs {', '.join(missing)}: {how}"


_registered: dict[str, SolverSpec] = {}


def register(spec: SolverSpec) -> SolverSpec:
    """Add (or replace) a solver at run time; returns the spec."""
    if not isinstance(spec, SolverSpec):
        raise TypeError(f"register takes a SolverSpec, got {type(spec).__name__}")
    _registered[spec.name] = spec
    return spec


def registered_names() -> tuple[str, ...]:
    """Every solver name: the built-ins in table order, then run-time registrations."""
    return (*BUILTIN_SOLVERS, *(n for n in _registered if n not in BUILTIN_SOLVERS))


def solver_spec(name: str) -> SolverSpec:
    """Return the spec of solver ``name`` (importing its module on first use)."""
    if name in _registered:
        return _registered[name]
    if name not in BUILTIN_SOLVERS:
        raise DeltaOCPError(f"solver must be one of {', '.join(registered_names())}, got {name!r}")
    spec = importlib.import_module(BUILTIN_SOLVERS[name]).SPEC
    _registered[name] = spec
    return spec


def __getattr__(name: str):
    if name == "SOLVER_NAMES":  # computed, so run-time registrations show up
        return registered_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: What a solver may raise for a bad numerical outcome: a SOLVER_ERROR result, not a crash.
SOLVER_FAILURES = (ArithmeticError, RuntimeError, ValueError, np.linalg.LinAlgError)


def available_options(spec: SolverSpec, options):
    """The validated options of ``spec``; SolverUnavailableError if its extra is missing."""
    missing = spec.missing_dependency()
    if missing:
        raise SolverUnavailableError(missing)
    return spec.options(options)


def solve(
    problem: SegmentTimeProblem, solver: str, *, seed: int = 0, options=None
) -> OptimizationResult:
    """Run ``solver`` on ``problem`` and return its certified :class:`OptimizationResult`.

    ``options`` is the solver's ``Options`` or a mapping of its fields. Raises
    :class:`SolverUnavailableError` if an optional dependency is missing, and
    :class:`~delta_ocp.errors.DeltaOCPError` for bad options; a solver that fails
    while solving gives a result with status SOLVER_ERROR, never an exception.
    """
    spec = solver_spec(solver)
    validated = available_options(spec, options)
    start = time.perf_counter()
    try:
        raw = spec.solve(problem, validated, seed)
    except SOLVER_FAILURES as exc:
        raw = RawSolution.failure(f"{type(exc).__name__}: {exc}")
    wall_time_s = time.perf_counter() - start
    return certified_result(problem, raw, solver=spec.name, seed=seed, wall_time_s=wall_time_s)


def solve_seeds(
    problem: SegmentTimeProblem, solver: str, seeds, *, options=None
) -> list[OptimizationResult]:
    """Return ``[solve(problem, solver, seed=s, options=options) for s in seeds]``.

    A solver with a joint path (``SolverSpec.solve_seeds``: the swarms) runs every seed
    at once; its results equal the one-by-one ones in everything but ``wall_time_s``,
    which is each seed's share of the joint run (its wall time / the number of seeds).
    Other solvers run seed by seed.
    """
    spec = solver_spec(solver)
    seeds = list(seeds)
    if spec.solve_seeds is None:
        return [solve(problem, solver, seed=seed, options=options) for seed in seeds]
    validated = available_options(spec, options)
    start = time.perf_counter()
    try:
        raws = spec.solve_seeds(problem, validated, seeds)
    except SOLVER_FAILURES as exc:
        raws = [RawSolution.failure(f"{type(exc).__name__}: {exc}")] * len(seeds)
    share_s = (time.perf_counter() - start) / max(len(seeds), 1)
    return [
        certified_result(problem, raw, solver=spec.name, seed=seed, wall_time_s=share_s)
        for raw, seed in zip(raws, seeds, strict=True)
    ]


def _total_time(raw: RawSolution, certificate) -> float:
    if certificate is None:
        return float("nan")
    if raw.segment_times_s is not None:  # the sum the solver minimised, to the last bit
        return float(np.sum(raw.segment_times_s))
    return certificate.duration_s


def certified_result(
    problem: SegmentTimeProblem, raw: RawSolution, *, solver: str, seed, wall_time_s: float
) -> OptimizationResult:
    """Return the :class:`OptimizationResult` whose verdict is the certificate's."""
    certificate = None
    if raw.key_points_mm is not None:  # the solver moved free key points: their knots
        problem = dataclasses.replace(problem, key_points_mm=raw.key_points_mm)
    if raw.trajectory is not None:
        certificate = problem.certify(raw.trajectory, raw.segment_times_s)
    if raw.failed or certificate is None:
        status = SolverStatus.SOLVER_ERROR
    elif certificate.feasible:
        status = SolverStatus.SUCCESS
    elif raw.infeasibility_proven:
        status = SolverStatus.INFEASIBLE
    else:
        status = SolverStatus.NOT_CERTIFIED
    nan = float("nan")
    return OptimizationResult(
        x=np.asarray(raw.x, dtype=float),
        fun=_total_time(raw, certificate),
        success=status is SolverStatus.SUCCESS,
        status=status,
        message=raw.message,
        nit=raw.nit,
        nfev=raw.nfev,
        wall_time_s=wall_time_s,
        solver=solver,
        seed=seed,
        velocity_ratio=certificate.velocity_ratio if certificate else nan,
        acceleration_ratio=certificate.acceleration_ratio if certificate else nan,
        jerk_ratio=certificate.jerk_ratio if certificate else nan,
        max_violation=certificate.max_violation if certificate else nan,
        history=dict(raw.history),
        info=dict(raw.info),
        certificate=certificate,
        trajectory=raw.trajectory,
        segment_times_s=raw.segment_times_s,
    )
