"""Solvers that misbehave on purpose, for the sweep's failure handling tests.

``register_fault_solvers()`` adds them to the registry of this process; the sweep's
local workers are forked, so they inherit the registrations.

- ``dies``: the worker process exits abruptly (``os._exit``) when the seed is 1;
- ``hangs``: sleeps ``sleep_s`` when the seed is 1 (past any short unit timeout);
- ``flaky``: exits abruptly the first time it runs for a seed (a marker file under
  ``marker_dir`` remembers it), then solves.

Every other call returns the all-upper-bound motion, which is certified feasible on the
sweep's tasks (the generator keeps only tasks feasible there).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from delta_ocp.result import RawSolution
from delta_ocp.solvers.registry import SolverSpec, register


@dataclass(frozen=True)
class FaultOptions:
    sleep_s: float = 30.0
    marker_dir: str = ""


def _upper(problem) -> RawSolution:
    times = problem.upper_bounds_s
    return RawSolution.from_segment_times(problem, times)


def _dies(problem, options, seed):
    if seed == 1:
        os._exit(3)
    return _upper(problem)


def _hangs(problem, options, seed):
    if seed == 1:
        time.sleep(options.sleep_s)
    return _upper(problem)


def _flaky(problem, options, seed):
    marker = Path(options.marker_dir) / f"seed{seed}"
    if not marker.exists():
        marker.touch()
        os._exit(3)
    return _upper(problem)


def register_fault_solvers() -> None:
    for name, solve in (("dies", _dies), ("hangs", _hangs), ("flaky", _flaky)):
        register(SolverSpec(name=name, label=name, options_type=FaultOptions, solve=solve))
