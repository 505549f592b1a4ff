"""Run every case × solver × seed of a config into an output folder, resumably.

The numbers of a run depend only on (case, solver, seed): every run seeds its
own generator, so the rows are identical for any ``jobs`` and any order of
completion; :class:`~experiments.store.RunStore` sorts them at the end.
"""

from __future__ import annotations

import logging
import math
import shutil
import sys
import time
import tomllib
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from delta_ocp.problem import SegmentTimeProblem
from delta_ocp.solvers.registry import solve

from .config import ConfigError, ExperimentConfig, SolverConfig
from .record import RunRecord
from .store import RunStore

__all__ = [
    "FinishedRun",
    "RunInterrupted",
    "RunOutcome",
    "RunSpec",
    "execute_run",
    "plan_runs",
    "run_experiment",
]

logger = logging.getLogger(__name__)

CONFIG_COPY = "config.toml"


class RunInterrupted(KeyboardInterrupt):
    """The run stopped before all rows were written (Ctrl-C, or the ``stop_after_rows`` hook)."""


@dataclass(frozen=True)
class RunSpec:
    """One solve: the case and its problem, the configured solver and the seed."""

    case: str
    solver: SolverConfig = field(repr=False)
    seed: int
    problem: SegmentTimeProblem = field(repr=False)

    @property
    def key(self) -> tuple[str, str, int]:
        """(case, solver label, seed): the row's identity in runs.csv."""
        return (self.case, self.solver.name, self.seed)


@dataclass(frozen=True)
class FinishedRun:
    """What a worker sends back: the row and the convergence history."""

    record: RunRecord
    history: dict

    @property
    def key(self) -> tuple[str, str, int]:
        """(case, solver label, seed)."""
        return self.record.key


@dataclass(frozen=True)
class RunOutcome:
    """What a finished run_experiment did."""

    out_dir: Path
    n_rows: int
    n_new_rows: int
    wall_time_s: float


def plan_runs(config: ExperimentConfig) -> list[RunSpec]:
    """Return every run of the config in the stable order (case, solver, seed)."""
    specs = []
    for case in config.cases:
        problem = config.problem(case)
        for solver in config.solvers:
            specs.extend(RunSpec(case.id, solver, seed, problem) for seed in solver.seeds)
    return specs


def stable_sort_key(config: ExperimentConfig):
    """Return key -> (case index, solver index, seed): the final order of runs.csv."""
    cases = {case.id: i for i, case in enumerate(config.cases)}
    solvers = {solver.name: i for i, solver in enumerate(config.solvers)}
    return lambda key: (cases[key[0]], solvers[key[1]], key[2])


def execute_run(spec: RunSpec) -> FinishedRun:
    """Solve one run and return its certified row and history. Never raises for a solver."""
    case, label, seed = spec.key
    try:
        result = solve(spec.problem, spec.solver.solver, seed=seed, options=spec.solver.options)
        return FinishedRun(RunRecord.from_result(case, label, seed, result), dict(result.history))
    except Exception as exc:  # one failed solve is a row, not a crashed experiment
        logger.warning("%s seed %d on %s failed: %s", label, seed, case, exc)
        return FinishedRun(RunRecord.failure(case, label, seed, exc), {})


def _completed(specs: list[RunSpec], jobs: int) -> Iterator[tuple]:
    """Yield execute_run results as they finish, in-process or on ``jobs`` processes."""
    if jobs <= 1 or len(specs) <= 1:
        for spec in specs:
            yield execute_run(spec)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        pending: set[Future] = {pool.submit(execute_run, spec) for spec in specs}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        finally:
            # On an interrupt, drop the queued runs; the running ones finish and are lost.
            pool.shutdown(wait=True, cancel_futures=True)


def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc="runs",
        unit="run",
        file=sys.stderr,
        disable=not (enabled and sys.stderr.isatty()),
        dynamic_ncols=True,
    )


def _check_resumable(config: ExperimentConfig, out_dir: Path) -> None:
    copy = out_dir / CONFIG_COPY
    if not copy.exists():
        return
    try:
        previous = tomllib.loads(copy.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--resume: {copy} is not valid TOML: {exc}") from exc
    if previous != tomllib.loads(config.source_text):
        raise ConfigError(
            f"--resume: the config differs from the one the run in {out_dir} started with "
            f"({copy}); run without --resume to start afresh"
        )


def run_experiment(
    config: ExperimentConfig,
    out_dir: str | Path,
    *,
    jobs: int = 1,
    resume: bool = False,
    progress: bool = True,
    plots: bool | None = None,
    stop_after_rows: int | None = None,
    config_path: str | Path | None = None,
    command_line: list[str] | None = None,
) -> RunOutcome:
    """Run the config's missing rows into ``out_dir``, then write tables, plots and metadata.

    Parameters
    ----------
    jobs : int
        Worker processes (1: in this process).
    resume : bool
        Keep the rows already in ``out_dir/runs.csv`` and run only the missing keys.
    plots : bool, optional
        Override the config's ``plots`` flag.
    stop_after_rows : int, optional
        Test hook: raise :class:`RunInterrupted` once this many new rows are written.
    config_path : path, optional
        The config file, copied verbatim into the folder (else its text is written).

    Raises
    ------
    ConfigError
        If ``resume`` and the folder was started with a different config.
    RunInterrupted
        On Ctrl-C or the test hook; the rows written so far are kept.
    """
    # Imported here: matplotlib and pandas cost a second that `ik`/`check` need not pay.
    from . import plots as plotting
    from . import provenance, tables

    start = time.perf_counter()
    out_dir = Path(out_dir)
    if resume:
        _check_resumable(config, out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if config_path is not None:
        shutil.copyfile(config_path, out_dir / CONFIG_COPY)
    else:
        (out_dir / CONFIG_COPY).write_text(config.source_text, encoding="utf-8")
    specs = plan_runs(config)
    n_segments = max(len(case.task.degrees) for case in config.cases)
    store = RunStore(out_dir, RunRecord.columns(n_segments), stable_sort_key(config), resume=resume)
    todo = [spec for spec in specs if spec.key not in store.done]
    logger.info(
        "%d runs planned, %d already in %s, %d to run on %d job(s)",
        len(specs),
        len(specs) - len(todo),
        out_dir,
        len(todo),
        jobs,
    )
    written = 0
    with _progress(len(todo), progress) as bar:
        for finished in _completed(todo, jobs):
            key, row = finished.key, finished.record.row()
            store.append(key, row, finished.history)
            written += 1
            bar.update(1)
            logger.debug(
                "finished %s: total %.6g s, %s",
                key,
                row.get("total_time_s", math.nan),
                row["status"],
            )
            if stop_after_rows is not None and written >= stop_after_rows and written < len(todo):
                raise RunInterrupted(f"stopped after {written} rows (stop_after_rows hook)")
    store.finalize()
    if config.plots if plots is None else plots:
        plotting.write_plots(config, out_dir)
    tables.write_tables(config, out_dir)  # after the plots: report.md links the figures
    wall_time_s = time.perf_counter() - start
    provenance.write_meta(out_dir, command_line=command_line, wall_time_s=wall_time_s)
    return RunOutcome(out_dir, len(store.rows), written, wall_time_s)
