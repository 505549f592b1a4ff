"""Experiment configuration: TOML text validated into frozen dataclasses.

Schema (units in the names; every key not listed here is an error)::

    name = "paper"                       # required; default output folder results/<name>/
    plots = true                         # default true: write the PNG figures

    [robot]                              # optional; defaults = the paper's robot (Table 1)
    base_radius_mm = 205.0               # R
    effector_radius_mm = 50.0            # r
    upper_arm_mm = 400.0                 # L1
    lower_arm_mm = 1000.0                # L2
    joint_limits_deg = [-40.0, 80.0]
    arm_angles_deg = [0.0, 120.0, 240.0]

    [task]                               # or [[tasks]] (a sweep over tasks)
    name = "task0"                       # optional; default "task<i>"
    points_mm = [[x, y, z], ...]         # required; n + 1 key points in path order
    degrees = [4, 3, 3, 4]               # default 4-3-3-4
    [task.clearance]                     # optional obstacle plane (delta_ocp/tasks/clearance.py)
    point_mm = [0.0, 0.0, 790.0]         # a point of the plane
    normal = [0.0, 0.0, 1.0]             # towards the free side
    first_key_point = 1                  # default 1; the span it covers, key-point indices
    last_key_point = 3                   # default n - 1

    [limits]                             # or [[limits]] (a sweep over limit sets)
    name = "limits0"                     # optional; default "limits<j>"
    max_velocity_rad_s = 10.0            # required
    max_acceleration_rad_s2 = 400.0      # optional (default: not limited)
    max_jerk_rad_s3 = 20000.0            # optional (default: not limited)
    segment_time_bounds_s = [0.05, 0.1]  # default [0.05, 0.1]

    [solvers.improved_pso]               # at least one solver table is required
    seeds = 30                           # int n -> seeds 0..n-1, or an explicit list; default 30
    particles = 20                       # PSOOptions.n_particles, default 20
    iterations = 200                     # PSOOptions.n_iterations, default 200
    # ...and any other pso.PSOOptions field (w_max, w_min, step_size,
    # velocity_clamp_fraction, bound_handling, constraint_handling, infeasible_fitness, ...)

    [solvers.standard_pso]               # same keys as improved_pso
    [solvers.ipopt]                      # seeds + IPOPTOptions (solvers/ipopt.py)

    [solvers.improved_pso_graded]        # a labelled variant: any other name plus
    solver = "improved_pso"              # the registry solver it configures (required)
    label = "improved PSO, graded"       # optional display label (tables, plots)
    constraint_handling = "graded"

Each solver table is validated by constructing that solver's ``Options`` dataclass
(the registry's ``SolverSpec.options``): unknown keys name the solver and the key,
bad values name the key and the value. Rows are ordered by solver: the registry's
solvers first (improved_pso, standard_pso, ipopt, ...), then labelled variants in
the order of the solver they configure, then by label.

Every task × limit-set combination is a *case* with the stable id
``"<task name>-<limits name>"`` (e.g. ``"task0-limits1"``); cases are ordered
tasks first, then limit sets, as written in the file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from delta_ocp import DeltaGeometry, DeltaOCPError, inverse_kinematics
from delta_ocp.tasks.clearance import ClearancePlane

from .config_fields import (
    _NAME_PATTERN,
    ConfigError,
    _bool,
    _check_keys,
    _name,
    _number,
    _numbers,
    _wrap,
    load_toml,
    read_config_text,
)
from .robot_config import RobotConfig, _robot, parse_robot

# The problem, the registry and the families are imported where they are used:
# `delta-ocp ik` reads only [robot] (parse_robot) and must start in a tenth of a second.
if TYPE_CHECKING:
    from pathlib import Path

    from delta_ocp.check.limits import KinematicLimits
    from delta_ocp.problem import SegmentTimeProblem

__all__ = [
    "Case",
    "ConfigError",
    "ExperimentConfig",
    "LimitsConfig",
    "RobotConfig",
    "SolverConfig",
    "TaskConfig",
    "load_config",
    "load_toml",
    "parse_config",
    "parse_robot",
    "read_config_text",
]

DEFAULT_SEEDS = 30
DEFAULT_TIME_BOUNDS_S = (0.05, 0.1)
DEFAULT_DEGREES = (4, 3, 3, 4)
#: At most this many seeds per solver: 1e9 seeds made a MemoryError building the list,
#: and 100,000 runs is already far beyond any statistic the report needs.
MAX_SEEDS = 100_000
#: At most this many segments per task: the spline system's structure holds
#: (n - 1) x (4n + 2)^2 floats twice (16 MB at 50), and no pick-and-place path needs more.
MAX_SEGMENTS = 50


# --- records ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class TaskConfig:
    """Key points (n + 1, 3) mm in path order and the degree of each of the n segments."""

    name: str
    points_mm: tuple[tuple[float, float, float], ...]
    degrees: tuple[int, ...] = DEFAULT_DEGREES
    clearance: ClearancePlane | None = None


@dataclass(frozen=True)
class LimitsConfig:
    """Joint limits (None = not limited) and the bounds of every segment time, s."""

    name: str
    max_velocity_rad_s: float
    max_acceleration_rad_s2: float | None = None
    max_jerk_rad_s3: float | None = None
    segment_time_bounds_s: tuple[float, float] = DEFAULT_TIME_BOUNDS_S

    def kinematic_limits(self) -> KinematicLimits:
        """Return the :class:`KinematicLimits` record."""
        from delta_ocp.check.limits import KinematicLimits

        return KinematicLimits(
            self.max_velocity_rad_s, self.max_acceleration_rad_s2, self.max_jerk_rad_s3
        )


@dataclass(frozen=True)
class SolverConfig:
    """One configured solver: its row label, the registry solver it runs, seeds and options.

    ``name`` is the label in runs.csv (the ``[solvers.<name>]`` table); ``solver`` the
    registry name it runs (``name`` itself unless the table labels a variant with
    ``solver = "..."``); ``options`` that solver's validated ``Options``; ``label`` the
    display label for tables and plots.
    """

    name: str
    solver: str
    seeds: tuple[int, ...]
    options: object
    label: str

    @property
    def spec(self):
        """The registry's :class:`~delta_ocp.solvers.registry.SolverSpec` of ``solver``."""
        from delta_ocp.solvers.registry import solver_spec

        return solver_spec(self.solver)


@dataclass(frozen=True)
class Case:
    """One task × limit-set combination; ``id`` is stable and unique within a config."""

    id: str
    task: TaskConfig
    limits: LimitsConfig


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment: every case's problem has been built once already."""

    name: str
    robot: RobotConfig
    tasks: tuple[TaskConfig, ...]
    limits: tuple[LimitsConfig, ...]
    solvers: tuple[SolverConfig, ...]
    plots: bool = True
    source_text: str = dataclasses.field(default="", repr=False, compare=False)
    problems: Mapping[str, SegmentTimeProblem] = dataclasses.field(
        default_factory=dict, repr=False, compare=False
    )

    @property
    def cases(self) -> tuple[Case, ...]:
        """Every task × limits combination, tasks outer, in file order."""
        return tuple(
            Case(f"{task.name}-{limits.name}", task, limits)
            for task in self.tasks
            for limits in self.limits
        )

    def case(self, case_id: str) -> Case:
        """Return the case with id ``case_id``."""
        for case in self.cases:
            if case.id == case_id:
                return case
        ids = ", ".join(c.id for c in self.cases)
        raise ConfigError(f"case must be one of {ids}, got {case_id!r}")

    def problem(self, case: Case | str) -> SegmentTimeProblem:
        """Return the :class:`SegmentTimeProblem` of a case (or case id)."""
        if isinstance(case, str):
            case = self.case(case)
        if case.id in self.problems:  # built once, when the config was parsed
            return self.problems[case.id]
        return build_problem(self.robot, case)

    def solver(self, name: str) -> SolverConfig:
        """Return the configuration of solver ``name``."""
        for solver in self.solvers:
            if solver.name == name:
                return solver
        raise ConfigError(f"solver {name!r} is not configured")


def build_problem(robot: RobotConfig, case: Case) -> SegmentTimeProblem:
    """Return the :class:`SegmentTimeProblem` of a case (IK of every key point)."""
    from delta_ocp.problem import SegmentTimeProblem

    return SegmentTimeProblem(
        key_points_mm=np.array(case.task.points_mm, dtype=float),
        limits=case.limits.kinematic_limits(),
        time_bounds_s=case.limits.segment_time_bounds_s,
        degrees=case.task.degrees,
        geometry=robot.geometry(),
        clearance=case.task.clearance,
    )


# --- parsing ---------------------------------------------------------------------------------


def load_config(path: str | Path) -> ExperimentConfig:
    """Return the validated config read from a TOML file."""
    return parse_config(read_config_text(path))


def parse_config(text: str) -> ExperimentConfig:
    """Return the validated config of TOML ``text``.

    Raises
    ------
    ConfigError
        On any invalid field, naming the field and the value. Every case's
        problem is built (inverse kinematics of every point, the degree
        sequence, the limits) so nothing can fail later for a reason of input.
    """
    data = load_toml(text)
    if isinstance(data, dict) and "sweep" in data:
        raise ConfigError("this config has a [sweep] table: run it with `delta-ocp sweep`")
    _check_keys("", data, required={"name", "solvers"}, allowed={"plots", "robot"}, either=True)
    name = _name("name", data["name"])
    plots = _bool("plots", data.get("plots", True))
    robot = _robot(data.get("robot", {}))
    geometry = _wrap("robot", robot.geometry)
    tasks = _tasks(data, geometry)
    limits = _limit_sets(data)
    solvers = _solvers(data["solvers"])
    config = ExperimentConfig(name, robot, tasks, limits, solvers, plots, text)
    problems = {
        case.id: _wrap(f"case {case.id}", lambda case=case: build_problem(robot, case))
        for case in config.cases
    }
    return dataclasses.replace(config, problems=problems)


def _table_list(data, single: str, plural: str) -> list[tuple[str, dict]]:
    """Return [(field prefix, table)] from ``[single]`` or ``[[plural]]`` (exactly one given)."""
    if single == plural:  # "limits": a table or an array of tables
        value = data.get(single)
        if value is None:
            raise ConfigError(f"{single} is required but missing")
        if isinstance(value, dict):
            return [(single, value)]
    else:
        if (single in data) == (plural in data):
            raise ConfigError(
                f"give exactly one of [{single}] or [[{plural}]], got "
                f"{'both' if single in data else 'neither'}"
            )
        if single in data:
            return [(single, data[single])]
        value = data[plural]
    if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
        raise ConfigError(f"{plural} must be a non-empty array of tables, got {value!r}")
    return [(f"{plural}[{i}]", table) for i, table in enumerate(value)]


def _unique_names(kind, items) -> None:
    names = [item.name for item in items]
    for name in names:
        if names.count(name) > 1:
            raise ConfigError(f"{kind} names must be unique, got {name!r} twice")


def _tasks(data, geometry: DeltaGeometry) -> tuple[TaskConfig, ...]:
    from delta_ocp.trajectory.family import spline_family

    tasks = []
    for index, (where, table) in enumerate(_table_list(data, "task", "tasks")):
        _check_keys(where, table, required={"points_mm"}, allowed={"name", "degrees", "clearance"})
        name = _name(f"{where}.name", table.get("name", f"task{index}"))
        degrees_value = table.get("degrees", list(DEFAULT_DEGREES))
        if not isinstance(degrees_value, list) or not all(
            isinstance(d, int) and not isinstance(d, bool) for d in degrees_value
        ):
            raise ConfigError(f"{where}.degrees must be a list of integers, got {degrees_value!r}")
        degrees = _wrap(f"{where}.degrees", lambda d=degrees_value: spline_family(tuple(d)))
        degrees = degrees.degrees
        if len(degrees) > MAX_SEGMENTS:
            raise ConfigError(
                f"{where}.degrees must give at most {MAX_SEGMENTS} segments, got {len(degrees)}"
            )
        points_value = table["points_mm"]
        if not isinstance(points_value, list):
            raise ConfigError(
                f"{where}.points_mm must be a list of [x, y, z], got {points_value!r}"
            )
        if len(points_value) != len(degrees) + 1:
            raise ConfigError(
                f"{where}.points_mm must have {len(degrees) + 1} points for degrees "
                f"{'-'.join(map(str, degrees))}, got {len(points_value)}"
            )
        points = tuple(
            _numbers(f"{where}.points_mm[{i}]", p, 3) for i, p in enumerate(points_value)
        )
        for i, point in enumerate(points):
            _wrap(
                f"{where}.points_mm[{i}] = {list(point)}",
                lambda p=point: inverse_kinematics(np.array(p), geometry),
            )
        clearance = None
        if "clearance" in table:
            clearance = _clearance(f"{where}.clearance", table["clearance"], len(degrees))
        tasks.append(TaskConfig(name, points, degrees, clearance))
    _unique_names("task", tasks)
    return tuple(tasks)


def _clearance(where, table, n_segments: int) -> ClearancePlane:
    _check_keys(
        where,
        table,
        required={"point_mm", "normal"},
        allowed={"first_key_point", "last_key_point"},
    )
    indices = {}
    for key in ("first_key_point", "last_key_point"):
        if key in table:
            value = table[key]
            if not isinstance(value, int) or isinstance(value, bool):
                raise ConfigError(f"{where}.{key} must be an integer, got {value!r}")
            indices[key] = value
    plane = _wrap(
        where,
        lambda: ClearancePlane(
            _numbers(f"{where}.point_mm", table["point_mm"], 3),
            _numbers(f"{where}.normal", table["normal"], 3),
            **indices,
        ),
    )
    _wrap(where, lambda: plane.segments(n_segments))
    return plane


def _limit_sets(data) -> tuple[LimitsConfig, ...]:
    from delta_ocp.problem import validate_time_bounds

    sets = []
    for index, (where, table) in enumerate(_table_list(data, "limits", "limits")):
        _check_keys(
            where,
            table,
            required={"max_velocity_rad_s"},
            allowed={"name", "max_acceleration_rad_s2", "max_jerk_rad_s3", "segment_time_bounds_s"},
        )
        name = _name(f"{where}.name", table.get("name", f"limits{index}"))
        values = {
            key: _number(f"{where}.{key}", table[key], positive=True)
            for key in ("max_velocity_rad_s", "max_acceleration_rad_s2", "max_jerk_rad_s3")
            if key in table
        }
        bounds = table.get("segment_time_bounds_s", list(DEFAULT_TIME_BOUNDS_S))
        bounds = _numbers(f"{where}.segment_time_bounds_s", bounds, 2)
        # The records own the ranges; the config only names the table in their errors.
        bounds = _wrap(f"{where}.segment_time_bounds_s", lambda b=bounds: validate_time_bounds(b))
        limits = LimitsConfig(name, segment_time_bounds_s=bounds, **values)
        _wrap(where, limits.kinematic_limits)
        sets.append(limits)
    _unique_names("limits", sets)
    return tuple(sets)


def _seeds(field, value) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= MAX_SEEDS:
            raise ConfigError(
                f"{field} must be a count in [1, {MAX_SEEDS}] or a list of seeds, got {value}"
            )
        return tuple(range(value))
    if isinstance(value, list) and len(value) > MAX_SEEDS:
        raise ConfigError(f"{field} must list at most {MAX_SEEDS} seeds, got {len(value)}")
    if (
        isinstance(value, list)
        and value
        and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)
    ):
        if len(set(value)) != len(value):
            raise ConfigError(f"{field} must not repeat a seed, got {value!r}")
        return tuple(value)
    raise ConfigError(
        f"{field} must be a count >= 1 or a list of distinct integers >= 0, got {value!r}"
    )


def _solvers(table) -> tuple[SolverConfig, ...]:
    from delta_ocp.solvers.registry import registered_names

    names = registered_names()
    if not isinstance(table, dict) or not table:
        raise ConfigError(f"solvers must configure at least one of {', '.join(names)}")
    solvers = [_solver(name, body, names) for name, body in table.items()]
    # Solver order is the registry's, not the file's, so row order never depends on layout.
    order = {solver: i for i, solver in enumerate(names)}
    solvers.sort(key=lambda s: (s.name != s.solver, order[s.solver], s.name))
    return tuple(solvers)


def _solver(name: str, body, names: tuple[str, ...]) -> SolverConfig:
    where = f"solvers.{name}"
    if not isinstance(body, dict):
        raise ConfigError(f"{where} must be a table, got {body!r}")
    solver = body.get("solver", name)
    if solver not in names:
        if "solver" in body:
            raise ConfigError(f"{where}.solver must be one of {', '.join(names)}, got {solver!r}")
        raise ConfigError(
            f"{where}: unknown solver {name!r}; use one of {', '.join(names)} "
            f'or label a variant with solver = "<one of them>"'
        )
    if not _NAME_PATTERN.match(name):
        raise ConfigError(f"{where}: solver label must match [A-Za-z0-9_.]+, got {name!r}")
    from delta_ocp.solvers.registry import solver_spec

    spec = solver_spec(solver)
    seeds = _seeds(f"{where}.seeds", body.get("seeds", DEFAULT_SEEDS))
    label = body.get("label", spec.label if name == solver else f"{spec.label} ({name})")
    if not isinstance(label, str) or not label.strip():
        raise ConfigError(f"{where}.label must be a non-empty string, got {label!r}")
    values = {k: v for k, v in body.items() if k not in ("seeds", "solver", "label")}
    try:
        options = spec.options(values)
    except DeltaOCPError as exc:  # the message names solver.key and the value
        raise ConfigError(str(exc).replace(f"{solver}.", f"{where}.", 1)) from exc
    return SolverConfig(name, solver, seeds, options, label)
