"""The ``[sweep]`` config: seeded random tasks × limit sets × solvers × seeds, validated.

Schema (units in the names; every key not listed here is an error)::

    name = "sweep"                       # required; default output folder results/<name>/
    plots = true                         # default true

    [sweep]
    tasks = 1000                         # required: tasks per geometry, 1..MAX_TASKS
    seed = 2026                          # required: the generator's seed (>= 0)
    segments = [4, 16]                   # number of segments (4 + via points), inclusive
    xy_mm = [-350.0, 350.0]              # x and y of pick and place
    z_mm = [700.0, 850.0]                # z of pick and place
    lift_mm = [20.0, 80.0]               # added to z at both ends (must not contain 0)
    mid_lift_mm = [0.0, 60.0]            # rise of the mid point over the lifted midpoint
    unit_timeout_s = 120.0               # per work unit (one solve); default 120
    chunk_target_s = 0.2                 # work per chunk sent to a worker; default 0.2

    [[sweep.geometries]]                 # optional; default one geometry "paper" (Table 1)
    name = "paper"
    base_radius_mm = 205.0               # ... any [robot] key ...
    xy_mm = [-300.0, 300.0]              # ... and any of the ranges above, overriding them

    [[limits]]                           # as in any config (one table or several)
    [solvers.improved_pso]               # as in any config

Task ``i`` of a geometry is :func:`~delta_ocp.tasks.random_tasks.random_gate_task` with
``seed``, ``index = i`` and a stream derived from the geometry's name, so it is the same
task whatever ``tasks`` says: a sweep extended from 100 to 1,000 tasks keeps its first
100. Every task must be feasible at its upper time bounds under *every* limit set (a
draw that is not is redrawn), so its tasks are the same for every limit set.

Validation draws task 0 of every geometry, so ranges that miss the workspace (an empty
workspace) and limits that no task can meet are one-line errors before anything runs.
"""

from __future__ import annotations

import dataclasses
import tomllib
import zlib
from dataclasses import dataclass
from functools import cached_property

from delta_ocp.problem import SegmentTimeProblem
from delta_ocp.tasks.random_tasks import LimitSet, RandomTask, TaskRanges, random_gate_task

from .config import (
    ConfigError,
    LimitsConfig,
    RobotConfig,
    SolverConfig,
    _bool,
    _check_keys,
    _limit_sets,
    _name,
    _number,
    _robot,
    _solvers,
    _unique_names,
    _wrap,
    load_toml,
)

__all__ = [
    "MAX_TASKS",
    "GeometryConfig",
    "SweepConfig",
    "UnitId",
    "is_sweep_config",
    "parse_sweep_config",
]

#: Case ids carry the task index in 6 digits, so they sort in task order as text too.
MAX_TASKS = 999_999
DEFAULT_UNIT_TIMEOUT_S = 120.0
DEFAULT_CHUNK_TARGET_S = 0.2
RANGE_KEYS = ("segments", "xy_mm", "z_mm", "lift_mm", "mid_lift_mm")
#: Beyond this many segments the spline system and the NLP grow without purpose.
MAX_SWEEP_SEGMENTS = 50


@dataclass(frozen=True)
class GeometryConfig:
    """One robot of the sweep and the ranges its tasks are drawn from."""

    name: str
    robot: RobotConfig
    ranges: TaskRanges

    @cached_property
    def geometry(self):
        """The :class:`~delta_ocp.DeltaGeometry`."""
        return self.robot.geometry()

    @property
    def stream(self) -> int:
        """The generator stream of this geometry: a stable hash of its name (crc32)."""
        return zlib.crc32(self.name.encode("utf-8"))


@dataclass(frozen=True)
class UnitId:
    """One work unit: task × geometry × limit set × solver × seed, all as indices/values."""

    task: int
    geometry: int
    limits: int
    solver: int
    seed: int


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep; work units are numbered 0 .. n_units - 1 in the stable order."""

    name: str
    n_tasks: int
    seed: int
    geometries: tuple[GeometryConfig, ...]
    limits: tuple[LimitsConfig, ...]
    solvers: tuple[SolverConfig, ...]
    unit_timeout_s: float = DEFAULT_UNIT_TIMEOUT_S
    chunk_target_s: float = DEFAULT_CHUNK_TARGET_S
    plots: bool = True
    source_text: str = dataclasses.field(default="", repr=False, compare=False)

    # --- the stable order: task, geometry, limit set, solver, seed ------------------------

    @cached_property
    def _solver_seeds(self) -> tuple[tuple[int, int], ...]:
        return tuple((i, seed) for i, s in enumerate(self.solvers) for seed in s.seeds)

    @property
    def units_per_task(self) -> int:
        """Work units of one task index (every geometry, limit set, solver and seed)."""
        return len(self.geometries) * len(self.limits) * len(self._solver_seeds)

    @property
    def n_units(self) -> int:
        """All work units of the sweep."""
        return self.n_tasks * self.units_per_task

    def unit(self, number: int) -> UnitId:
        """Return work unit ``number`` (0-based, in the stable order)."""
        if not 0 <= number < self.n_units:
            raise IndexError(f"unit {number} outside 0..{self.n_units - 1}")
        task, rest = divmod(number, self.units_per_task)
        per_geometry = len(self.limits) * len(self._solver_seeds)
        geometry, rest = divmod(rest, per_geometry)
        limits, rest = divmod(rest, len(self._solver_seeds))
        solver, seed = self._solver_seeds[rest]
        return UnitId(task, geometry, limits, solver, seed)

    def case_id(self, unit: UnitId) -> str:
        """``t<task, 6 digits>-<geometry>-<limits>``: stable whatever the number of tasks."""
        geometry, limits = self.geometries[unit.geometry].name, self.limits[unit.limits].name
        return f"t{unit.task:06d}-{geometry}-{limits}"

    def key(self, number: int) -> tuple[str, str, int]:
        """(case, solver label, seed) of unit ``number``: its identity in runs.csv."""
        unit = self.unit(number)
        return (self.case_id(unit), self.solvers[unit.solver].name, unit.seed)

    # --- tasks and problems ----------------------------------------------------------------

    @cached_property
    def limit_sets(self) -> tuple[LimitSet, ...]:
        """The limit sets as the generator takes them."""
        return tuple(
            LimitSet(limits.kinematic_limits(), limits.segment_time_bounds_s)
            for limits in self.limits
        )

    def task(self, index: int, geometry: int) -> RandomTask:
        """Task ``index`` of geometry number ``geometry``."""
        g = self.geometries[geometry]
        return random_gate_task(
            g.geometry, g.ranges, self.limit_sets, seed=self.seed, index=index, stream=g.stream
        )

    def problem(self, task: RandomTask, geometry: int, limits: int) -> SegmentTimeProblem:
        """The segment-time problem of a task under limit set number ``limits``."""
        return task.problem(self.limit_sets[limits], self.geometries[geometry].geometry)

    @property
    def max_segments(self) -> int:
        """The most segments any task can have (the number of t_k columns)."""
        return max(g.ranges.segments[1] for g in self.geometries)


def is_sweep_config(text: str) -> bool:
    """Whether TOML ``text`` has a ``[sweep]`` table (False for text that is not TOML)."""
    try:
        return "sweep" in tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeError):
        return False


def parse_sweep_config(text: str) -> SweepConfig:
    """Return the validated sweep config of TOML ``text``; ConfigError naming field and value."""
    data = load_toml(text)
    _check_keys("", data, required={"name", "sweep", "limits", "solvers"}, allowed={"plots"})
    name = _name("name", data["name"])
    plots = _bool("plots", data.get("plots", True))
    sweep = data["sweep"]
    _check_keys(
        "sweep",
        sweep,
        required={"tasks", "seed"},
        allowed={"geometries", "unit_timeout_s", "chunk_target_s", *RANGE_KEYS},
    )
    n_tasks = _count("sweep.tasks", sweep["tasks"], 1, MAX_TASKS)
    seed = _count("sweep.seed", sweep["seed"], 0, 2**63 - 1)
    defaults = _ranges("sweep", sweep, TaskRanges())
    geometries = _geometries(sweep.get("geometries"), defaults)
    config = SweepConfig(
        name=name,
        n_tasks=n_tasks,
        seed=seed,
        geometries=geometries,
        limits=_limit_sets(data),
        solvers=_solvers(data["solvers"]),
        unit_timeout_s=_number(
            "sweep.unit_timeout_s",
            sweep.get("unit_timeout_s", DEFAULT_UNIT_TIMEOUT_S),
            positive=True,
        ),
        chunk_target_s=_number(
            "sweep.chunk_target_s",
            sweep.get("chunk_target_s", DEFAULT_CHUNK_TARGET_S),
            positive=True,
        ),
        plots=plots,
        source_text=text,
    )
    for index, geometry in enumerate(geometries):  # an empty workspace or impossible limits
        where = f"sweep.geometries[{index}] ({geometry.name})"
        _wrap(f"{where}: task 0", lambda i=index: config.task(0, i))
    return config


def _count(field, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{field} must be an integer in [{low}, {high}], got {value!r}")
    return value


def _pair(field, value) -> list:
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{field} must be [low, high], got {value!r}")
    return value


def _ranges(where: str, table: dict, base: TaskRanges) -> TaskRanges:
    values = {}
    for key in RANGE_KEYS:
        if key not in table:
            continue
        field = f"{where}.{key}"
        pair = _pair(field, table[key])
        if key == "segments":
            values[key] = tuple(
                _count(f"{field}[{i}]", v, 4, MAX_SWEEP_SEGMENTS) for i, v in enumerate(pair)
            )
        else:
            values[key] = tuple(_number(f"{field}[{i}]", v) for i, v in enumerate(pair))
    ranges = _wrap(where, lambda: dataclasses.replace(base, **values))
    return ranges


def _geometries(value, defaults: TaskRanges) -> tuple[GeometryConfig, ...]:
    if value is None:
        return (GeometryConfig("paper", RobotConfig(), defaults),)
    if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
        raise ConfigError(f"sweep.geometries must be a non-empty array of tables, got {value!r}")
    robot_keys = {f.name for f in dataclasses.fields(RobotConfig)}
    geometries = []
    for index, table in enumerate(value):
        where = f"sweep.geometries[{index}]"
        _check_keys(where, table, required={"name"}, allowed=robot_keys | set(RANGE_KEYS))
        name = _name(f"{where}.name", table["name"])
        robot = _robot({k: v for k, v in table.items() if k in robot_keys})
        _wrap(where, robot.geometry)
        ranges = _ranges(where, table, defaults)
        geometries.append(GeometryConfig(name, robot, ranges))
    _unique_names("sweep.geometries", geometries)
    return tuple(geometries)
