"""What a sweep worker runs: a chunk of work units named by numbers, rows back.

A chunk is ``(config text, first unit, end unit)``: ids, never built problems. Each
worker process parses the config once, draws and builds each task's problems once
(``lru_cache``), and the solvers cache their own CasADi NLPs per shape
(``segment_nlp``), so a worker pays each build once however many chunks it runs.
The numbers of a row depend on the unit alone, never on the chunk or the worker.
"""

from __future__ import annotations

import math
from functools import lru_cache

from .blas_threads import pin_blas_threads
from .record import RunRecord
from .runner import RunSpec, execute_run
from .sweep_config import SweepConfig, parse_sweep_config

__all__ = ["SWEEP_COLUMNS", "columns", "run_chunk", "unit_row"]

#: Columns a sweep adds to the run record's: where the row's task comes from, its size,
#: the redraws it took, and how many attempts the unit needed (1 unless a worker died or
#: timed out; ``first_status`` then says which).
SWEEP_COLUMNS = (
    "task",
    "geometry",
    "limits",
    "n_segments",
    "redraws_key_points",
    "redraws_joint_range",
    "redraws_limits",
    "attempts",
    "first_status",
)


def columns(config: SweepConfig) -> list[str]:
    """The runs.csv header of a sweep."""
    return [*RunRecord.columns(config.max_segments), *SWEEP_COLUMNS]


@lru_cache(maxsize=4)
def _config(text: str) -> SweepConfig:
    return parse_sweep_config(text)


@lru_cache(maxsize=64)
def _task(text: str, index: int, geometry: int):
    return _config(text).task(index, geometry)


@lru_cache(maxsize=64)
def _problem(text: str, index: int, geometry: int, limits: int):
    return _config(text).problem(_task(text, index, geometry), geometry, limits)


def _context(config: SweepConfig, unit, task) -> dict:
    return {
        "task": unit.task,
        "geometry": config.geometries[unit.geometry].name,
        "limits": config.limits[unit.limits].name,
        "n_segments": task.n_segments,
        "redraws_key_points": task.redraws.key_points,
        "redraws_joint_range": task.redraws.joint_range,
        "redraws_limits": task.redraws.limits,
        "attempts": 1,
        "first_status": "",
    }


def unit_row(text: str, number: int) -> dict:
    """Solve work unit ``number`` of the sweep config ``text``; return its row."""
    config = _config(text)
    unit = config.unit(number)
    task = _task(text, unit.task, unit.geometry)
    problem = _problem(text, unit.task, unit.geometry, unit.limits)
    spec = RunSpec(config.case_id(unit), config.solvers[unit.solver], unit.seed, problem)
    row = execute_run(spec).record.row()
    return row | _context(config, unit, task)


def failed_row(config: SweepConfig, number: int, status: str, message: str) -> dict:
    """The row of a unit whose worker died or timed out on every attempt (nothing solved)."""
    unit = config.unit(number)
    case, solver, seed = config.key(number)
    row = RunRecord(case=case, solver=solver, seed=seed, status=status, message=message).row()
    context = {
        "task": unit.task,
        "geometry": config.geometries[unit.geometry].name,
        "limits": config.limits[unit.limits].name,
    }
    try:  # the task itself is cheap and safe to draw here; its solve is what failed
        task = config.task(unit.task, unit.geometry)
        context |= {
            "n_segments": task.n_segments,
            "redraws_key_points": task.redraws.key_points,
            "redraws_joint_range": task.redraws.joint_range,
            "redraws_limits": task.redraws.limits,
        }
    except ValueError:
        pass
    return row | context | {"wall_time_s": math.nan}


def run_chunk(text: str, start: int, stop: int) -> list[tuple[int, dict]]:
    """Run units ``start .. stop - 1`` of config ``text``; return [(unit number, row)]."""
    pin_blas_threads()  # a Dask worker is no child of the CLI: pin it here (idempotent)
    return [(number, unit_row(text, number)) for number in range(start, stop)]
