"""Run every case × solver × seed of a config into an output folder, resumably.

The numbers of a run depend only on (case, solver, seed): every run seeds its
own generator, so the rows are identical for any ``jobs`` and any order of
completion; :class:`~experiments.store.RunStore` sorts them at the end. The seeds
of a swarm solver on one case are one work item (:class:`RunBatch`), solved in one
joint run (``delta_ocp.solvers.registry.solve_seeds``) whose rows equal the
one-by-one rows; each row's ``wall_time_s`` is its share of the joint run.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import signal
import sys
import threading
import time
import tomllib
from collections.abc import Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

from delta_ocp._logging import get_logger
from delta_ocp.problem import SegmentTimeProblem
from delta_ocp.solvers.registry import solve, solve_seeds

from . import provenance
from .config import ConfigError, ExperimentConfig, SolverConfig
from .record import RunRecord
from .store import JournalError, RunStore, load_journal
from .workers import completed, effective_jobs, worker_pool

__all__ = [
    "FinishedRun",
    "OutputWriteError",
    "RunBatch",
    "RunInterrupted",
    "RunOutcome",
    "RunSpec",
    "RunTerminated",
    "WorkerDied",
    "check_output_folder",
    "create_folder",
    "execute_batch",
    "execute_run",
    "folder_lock",
    "plan_batches",
    "plan_runs",
    "run_experiment",
    "sigterm_as_interrupt",
]

logger = get_logger(__name__)

CONFIG_COPY = "config.toml"
#: Held (flock) by the run writing the folder; see :func:`folder_lock`.
LOCK_FILE = ".delta-ocp.lock"
#: Kernel file systems: writing "results" there is never meant (and may do harm).
VIRTUAL_FILE_SYSTEMS = (Path("/proc"), Path("/sys"))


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
class RunBatch:
    """Runs solved as one work item: a swarm solver's seeds on one case, else one run."""

    specs: tuple[RunSpec, ...]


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
    #: Wall time of each step of the run (prepare, runs, store, plots, tables), s.
    phases_s: dict[str, float] = field(default_factory=dict)


def runnable_solvers(config: ExperimentConfig) -> list[SolverConfig]:
    """The configured solvers whose optional packages are installed; one line per skipped one."""
    runnable = []
    for solver in config.solvers:
        missing = solver.spec.missing_dependency()
        if missing:
            logger.warning("skipping [solvers.%s]: %s", solver.name, missing)
        else:
            runnable.append(solver)
    return runnable


def plan_runs(config: ExperimentConfig) -> list[RunSpec]:
    """Return every run of the config in the stable order (case, solver, seed).

    A solver whose optional dependency is missing is skipped (one warning line each);
    the other rows run as usual.
    """
    solvers = runnable_solvers(config)
    specs = []
    for case in config.cases:
        problem = config.problem(case)
        for solver in solvers:
            specs.extend(RunSpec(case.id, solver, seed, problem) for seed in solver.seeds)
    return specs


def plan_batches(specs: list[RunSpec]) -> list[RunBatch]:
    """Group the runs of each (case, solver label) whose solver runs seeds jointly.

    Batches keep the order of their first run; other solvers' runs stay one per batch
    (finer work items balance the workers better and lose less to an interrupt).
    """
    batches: list[RunBatch | tuple[str, str]] = []
    joint: dict[tuple[str, str], list[RunSpec]] = {}
    for spec in specs:
        if spec.solver.spec.solve_seeds is None:
            batches.append(RunBatch((spec,)))
            continue
        group = (spec.case, spec.solver.name)
        if group not in joint:
            joint[group] = []
            batches.append(group)
        joint[group].append(spec)
    return [b if isinstance(b, RunBatch) else RunBatch(tuple(joint[b])) for b in batches]


def stable_sort_key(config: ExperimentConfig):
    """Return key -> (case index, solver index, seed): the final order of runs.csv."""
    cases = {case.id: i for i, case in enumerate(config.cases)}
    solvers = {solver.name: i for i, solver in enumerate(config.solvers)}
    return lambda key: (cases[key[0]], solvers[key[1]], key[2])


def motion_history(result) -> dict:
    """The motion of an answer that is not a spline of the case (OCP, TOPP-RA, Ruckig).

    Its breakpoints and normalised coefficients go into histories.jsonl so the plots can
    draw it; a spline answer is rebuilt from its t_k columns instead.
    """
    if result.segment_times_s is not None or result.trajectory is None:
        return {}
    return {
        "motion_breakpoints_s": result.trajectory.breakpoints_s,
        "motion_coefficients": result.trajectory.coefficients,
    }


def _finished(spec: RunSpec, result) -> FinishedRun:
    case, label, seed = spec.key
    history = dict(result.history) | motion_history(result)
    return FinishedRun(RunRecord.from_result(case, label, seed, result, spec.problem), history)


def _failed(spec: RunSpec, exc: Exception) -> FinishedRun:
    case, label, seed = spec.key
    logger.warning("%s seed %d on %s failed: %s", label, seed, case, exc)
    return FinishedRun(RunRecord.failure(case, label, seed, exc), {})


def execute_run(spec: RunSpec) -> FinishedRun:
    """Solve one run and return its certified row and history. Never raises for a solver."""
    try:
        result = solve(
            spec.problem, spec.solver.solver, seed=spec.seed, options=spec.solver.options
        )
        return _finished(spec, result)
    except Exception as exc:  # one failed solve is a row, not a crashed experiment
        return _failed(spec, exc)


def execute_batch(batch: RunBatch) -> list[FinishedRun]:
    """Solve a batch (several seeds jointly) and return its rows in order. Never raises."""
    if len(batch.specs) == 1:
        return [execute_run(batch.specs[0])]
    first = batch.specs[0]
    seeds = [spec.seed for spec in batch.specs]
    try:
        results = solve_seeds(
            first.problem, first.solver.solver, seeds, options=first.solver.options
        )
        return [_finished(spec, result) for spec, result in zip(batch.specs, results, strict=True)]
    except Exception as exc:  # a failed joint solve fails its rows, not the experiment
        return [_failed(spec, exc) for spec in batch.specs]


def _progress(total: int, enabled: bool, file=None):
    """A progress bar on stderr (a terminal only) with count, elapsed time, ETA and rate."""
    from tqdm import tqdm

    class _Bar(tqdm):
        # No monitor thread: the pools fork, and forking a process with threads can deadlock.
        monitor_interval = 0

    file = sys.stderr if file is None else file
    return _Bar(
        total=total,
        desc="runs",
        unit="run",
        file=file,
        disable=not (enabled and file.isatty()),
        dynamic_ncols=True,
        # Runs finish in bursts on several workers: the average since the start is the
        # steadiest rate, hence ETA.
        smoothing=0.0,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
        "[{elapsed}<{remaining}, {rate_fmt}]",
    )


def previous_config(out_dir: Path) -> dict | None:
    """The config the run in ``out_dir`` started with (its copy), or None if it has none."""
    copy = out_dir / CONFIG_COPY
    if not copy.exists():
        return None
    try:
        return tomllib.loads(copy.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"--resume: {copy} is not valid TOML: {exc}") from exc


def _check_resumable(config: ExperimentConfig, out_dir: Path) -> None:
    previous = previous_config(out_dir)
    copy = out_dir / CONFIG_COPY
    if previous is not None and previous != tomllib.loads(config.source_text):
        raise ConfigError(
            f"--resume: the config differs from the one the run in {out_dir} started with "
            f"({copy}); run without --resume to start afresh"
        )


def _load_resumable_journal(out_dir: Path, columns, planned) -> None:
    """Validate the folder's journal for ``--resume`` without writing anything."""
    try:
        load_journal(out_dir, columns, planned)
    except JournalError as exc:
        raise ConfigError(f"--resume: {exc}; run without --resume to start afresh") from None


def _exists(path: Path) -> bool:
    return os.path.exists(path)  # False, not an error, behind a folder we may not enter


def check_output_folder(out_dir: Path, flag: str = "--out") -> None:
    """Raise ConfigError (naming ``flag``) unless ``out_dir`` can be a writable folder.

    Nothing is created: the folder and its parents are made only after every check.
    """
    where = f"{flag} {str(out_dir)!r}"
    if _exists(out_dir) and not out_dir.is_dir():
        raise ConfigError(f"{where} exists and is not a folder")
    resolved = out_dir.resolve()
    for root in VIRTUAL_FILE_SYSTEMS:
        if resolved == root or root in resolved.parents:
            raise ConfigError(f"{where} is under {root}, a virtual file system of the kernel")
    existing = next(p for p in (resolved, *resolved.parents) if _exists(p))
    if not existing.is_dir():
        raise ConfigError(f"{where} is under {str(existing)!r}, a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{where}: the folder {str(existing)!r} is not writable")


def create_folder(out_dir: Path, flag: str = "--out") -> None:
    """Make ``out_dir`` and its parents; ConfigError (naming ``flag``) if that fails."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            f"{flag} {str(out_dir)!r}: cannot create the folder ({exc.strerror})"
        ) from None


@contextlib.contextmanager
def folder_lock(out_dir: Path) -> Iterator[None]:
    """Hold ``out_dir``'s lock file for the block; ConfigError if another run holds it.

    The lock is an OS file lock (flock): the kernel releases it when its holder dies,
    even by SIGKILL, so a stale lock file never blocks a later run.
    """
    from filelock import FileLock, Timeout

    path = out_dir / LOCK_FILE
    lock = FileLock(path, timeout=0)
    try:
        lock.acquire()
    except Timeout:
        raise ConfigError(
            f"--out {str(out_dir)!r} is in use by another delta-ocp run (it holds {path}); "
            "wait for it to finish or choose another --out"
        ) from None
    except OSError as exc:
        raise ConfigError(
            f"--out {str(out_dir)!r}: cannot create {path} ({exc.strerror})"
        ) from None
    try:
        yield
    finally:
        lock.release()


class RunTerminated(RunInterrupted):
    """The run received SIGTERM; handled like Ctrl-C (rows kept, resumable)."""


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`RunTerminated` in the main thread.

    A second SIGTERM during the clean-up takes the default action (ends the process):
    whoever insists is obeyed. Outside the main thread (no signal handling) a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _terminate(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise RunTerminated("SIGTERM")

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class OutputWriteError(RuntimeError):
    """Writing the output folder failed (full disk, I/O error); the journal stays resumable."""


class WorkerDied(RuntimeError):
    """A worker process ended abruptly (killed, out of memory); the journal stays resumable."""


def _write_error(exc: OSError, out_dir: Path, store: RunStore | None) -> OutputWriteError:
    kept = len(store.rows) if store is not None else 0
    return OutputWriteError(
        f"writing {exc.filename or out_dir} failed ({exc.strerror or exc}); the {kept} rows "
        "finished so far are kept, rerun with --resume once it is fixed"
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

    Everything is validated before the folder is touched; the folder is then locked
    (:func:`folder_lock`) for the whole run.

    Parameters
    ----------
    jobs : int
        Worker processes (1: in this process); capped at the number of runs (of cases,
        for the plots) and at :data:`~experiments.workers.MAX_JOBS_PER_CORE` per core.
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
        If ``jobs < 1``, ``out_dir`` cannot be a writable folder, another run holds it,
        or ``resume`` and the folder holds another config's or a damaged journal.
    RunInterrupted
        On Ctrl-C, SIGTERM (:class:`RunTerminated`, within :func:`sigterm_as_interrupt`)
        or the test hook; the rows written so far are kept.
    OutputWriteError
        If writing fails midway (e.g. a full disk); the rows written so far are kept.
    WorkerDied
        If a worker process ends abruptly (e.g. out of memory); the rows are kept.
    """
    start = time.perf_counter()
    phases = _Phases()
    out_dir = Path(out_dir)
    if jobs < 1:
        raise ConfigError(f"jobs must be >= 1, got {jobs}")
    check_output_folder(out_dir)
    specs = plan_runs(config)
    n_segments = max(len(case.task.degrees) for case in config.cases)
    columns = RunRecord.columns(n_segments)
    planned = {spec.key for spec in specs}
    if resume:
        _check_resumable(config, out_dir)
        _load_resumable_journal(out_dir, columns, planned)
    create_folder(out_dir)
    with folder_lock(out_dir):
        store = None
        try:
            if resume:  # again under the lock: a run that held it may have changed the folder
                _check_resumable(config, out_dir)
            try:  # validates the journal (again, under the lock) before rewriting it
                store = RunStore(
                    out_dir, columns, stable_sort_key(config), resume=resume, valid_keys=planned
                )
            except JournalError as exc:
                raise ConfigError(f"--resume: {exc}") from None
            _write_config_copy(config, config_path, out_dir)
            todo = [spec for spec in specs if spec.key not in store.done]
            phases.lap("prepare")
            try:
                written = _execute_runs(todo, store, jobs, progress, stop_after_rows)
                phases.lap("runs")
                _write_outputs(config, out_dir, store, jobs, plots, phases)
            except BrokenProcessPool as exc:
                raise WorkerDied(
                    f"a worker process died abruptly ({exc}); the {len(store.rows)} rows "
                    "finished so far are kept, rerun with --resume"
                ) from exc
            wall_time_s = time.perf_counter() - start
            provenance.write_meta(
                out_dir, command_line=command_line, wall_time_s=wall_time_s, phases_s=phases.s
            )
        except OSError as exc:
            raise _write_error(exc, out_dir, store) from exc
    logger.info("wall time by step: %s", ", ".join(f"{k} {v:.2f} s" for k, v in phases.s.items()))
    return RunOutcome(out_dir, len(store.rows), written, wall_time_s, phases.s)


class _Phases:
    """Wall time of consecutive steps: ``lap(name)`` closes the step that just ended."""

    def __init__(self) -> None:
        self.s: dict[str, float] = {}
        self._last = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.s[name] = now - self._last
        self._last = now


def _write_config_copy(config: ExperimentConfig, config_path, out_dir: Path) -> None:
    if config_path is not None:
        shutil.copyfile(config_path, out_dir / CONFIG_COPY)
    else:
        (out_dir / CONFIG_COPY).write_text(config.source_text, encoding="utf-8")


def _execute_runs(
    todo: list[RunSpec], store: RunStore, jobs: int, progress: bool, stop_after_rows
) -> int:
    """Run ``todo`` on up to ``jobs`` workers into ``store``; return the rows written."""
    n_jobs = effective_jobs(jobs, len(todo))
    logger.info(
        "%d runs already in %s, %d to run on %d job(s)",
        len(store.done),
        store.out_dir,
        len(todo),
        n_jobs,
    )
    written = 0
    # The pool starts before the bar so that no bar thread exists when the workers fork.
    with store, worker_pool(n_jobs) as pool, _progress(len(todo), progress) as bar:
        with _logging_beside(bar):
            for batch in completed(pool, execute_batch, plan_batches(todo)):
                for finished in batch:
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
                    if stop_after_rows is not None and stop_after_rows <= written < len(todo):
                        raise RunInterrupted(f"stopped after {written} rows (stop_after_rows hook)")
    return written


def _logging_beside(bar):
    """Route log lines around the progress bar when it is shown (else leave logging alone)."""
    if bar.disable:
        return contextlib.nullcontext()
    from tqdm.contrib.logging import logging_redirect_tqdm

    return logging_redirect_tqdm(tqdm_class=type(bar))


def _write_outputs(config, out_dir: Path, store: RunStore, jobs: int, plots, phases) -> None:
    # Imported here: matplotlib and pandas cost a second that `ik`/`check` need not pay.
    from . import plots as plotting
    from . import tables

    store.finalize()
    phases.lap("store")
    if config.plots if plots is None else plots:
        plotting.write_plots(config, out_dir, jobs=jobs)
        phases.lap("plots")
    tables.write_tables(config, out_dir)  # after the plots: report.md links the figures
    phases.lap("tables")
