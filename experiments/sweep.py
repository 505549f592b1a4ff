"""Run a ``[sweep]`` config: thousands of work units in chunks, rows streamed in order.

The dispatcher keeps at most one chunk per worker in flight, so every chunk it sends
starts at once and its deadline (``unit_timeout_s`` per unit) is a real timeout. Chunks
grow to about ``chunk_target_s`` of work from the measured cost per unit, so scheduling
costs little; their size never changes a row (a row depends on its unit alone).

Failures (a worker that dies, a chunk past its deadline, any exception from the
executor) are handled the same way on every executor:

- a failed start is counted for every unit of the failed chunk (which of its units
  was at fault cannot be told; a dead local worker breaks its whole pool, so every
  chunk in flight fails with it), and each is retried once, alone, so the retry's
  outcome is that unit's own; a second failure is the unit's row, with status
  ``timeout`` or ``worker_died``; ``attempts`` counts the starts and ``first_status``
  keeps the first failure's status;
- chunks killed only because a timeout restarted every worker are not at fault: their
  units are rerun alone with nothing counted;
- the rest of the sweep goes on.

Rows are written strictly in the stable unit order (:mod:`experiments.sweep_journal`),
so an interrupted sweep's runs.csv is a prefix of the finished one and ``--resume``
continues from its last row.
"""

from __future__ import annotations

import heapq
import math
import shutil
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from delta_ocp._logging import get_logger

from . import provenance
from .config import ConfigError
from .executors import make_executor
from .runner import (
    CONFIG_COPY,
    RunInterrupted,
    _progress,
    check_output_folder,
    create_folder,
    folder_lock,
    previous_config,
)
from .store import RUNS_FILE, JournalError
from .sweep_config import SweepConfig
from .sweep_journal import SweepJournal, journal_prefix_length
from .sweep_units import columns, failed_row, run_chunk

__all__ = ["SweepOutcome", "run_sweep"]

logger = get_logger(__name__)

#: A chunk never holds more units than this (a slow unit then delays few others).
MAX_CHUNK_UNITS = 256
#: Weight of the newest chunk in the running mean cost per unit.
COST_SMOOTHING = 0.3
TIMEOUT, WORKER_DIED = "timeout", "worker_died"
#: Attributable failures after which a unit's row is its failure.
MAX_ATTEMPTS = 2


@dataclass(frozen=True)
class SweepOutcome:
    """What a finished run_sweep did."""

    out_dir: Path
    n_rows: int
    n_new_rows: int
    wall_time_s: float
    n_failures: int
    peak_rss_mb: float | None = None
    peak_worker_rss_mb: float | None = None


def _peak_rss_mb() -> tuple[float | None, float | None]:
    """Peak resident memory of this process and of its largest finished child, MB."""
    try:
        import resource
    except ImportError:  # not on this platform
        return None, None
    # ru_maxrss is in kB on Linux (bytes on macOS, where this reads 1024 x too high).
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return own, children or None


@dataclass
class _Chunk:
    start: int
    stop: int
    deadline: float
    alone: bool  # a suspect retried alone

    @property
    def units(self) -> range:
        return range(self.start, self.stop)


@dataclass
class _Dispatcher:
    """Sends chunks, collects rows, handles failures; writes rows in unit order."""

    config: SweepConfig
    executor: object
    journal: SweepJournal
    bar: object
    next_unit: int
    stop_after_rows: int | None = None
    written: int = 0
    failures: int = 0
    cost_per_unit_s: float | None = None
    ready: dict = field(default_factory=dict)
    in_flight: dict = field(default_factory=dict)
    suspects: list = field(default_factory=list)  # a heap of unit numbers
    attempts: dict = field(default_factory=dict)  # unit -> (failures, first status)

    def run(self) -> None:
        next_write = self.next_unit
        while next_write < self.config.n_units:
            self._fill()
            self._collect()
            while next_write in self.ready:
                self.journal.append(self.ready.pop(next_write))
                next_write += 1
                self.written += 1
                self.bar.update(1)
                if self.stop_after_rows is not None and self.written >= self.stop_after_rows:
                    if next_write < self.config.n_units:
                        raise RunInterrupted(f"stopped after {self.written} rows (test hook)")

    # --- sending ---------------------------------------------------------------------------

    def _chunk_size(self) -> int:
        if self.cost_per_unit_s is None:
            return 1
        target = self.config.chunk_target_s / max(self.cost_per_unit_s, 1e-6)
        return int(min(MAX_CHUNK_UNITS, max(1, math.ceil(target))))

    def _send(self, start: int, stop: int, alone: bool) -> bool:
        """Submit units ``start..stop-1``; False if the executor broke since the last wait.

        A local pool breaks when a worker dies, and may do so between ``wait`` and the
        next submit: its chunks in flight then fail at the next ``_collect``, which
        resets it, so the chunk is sent later. With nothing in flight to tell, the pool
        is reset here and the chunk sent to the fresh one.
        """
        deadline = time.monotonic() + self.config.unit_timeout_s * (stop - start)
        try:
            future = self.executor.submit(run_chunk, self.config.source_text, start, stop)
        except Exception as exc:  # the executor's: a pool broken by a dead worker
            logger.warning("could not send units %d..%d: %s", start, stop - 1, exc)
            if self.in_flight:
                return False
            self.executor.reset()
            future = self.executor.submit(run_chunk, self.config.source_text, start, stop)
        self.in_flight[future] = _Chunk(start, stop, deadline, alone)
        logger.debug("sent units %d..%d%s", start, stop - 1, " (alone)" if alone else "")
        return True

    def _fill(self) -> None:
        if self.suspects:  # alone: nothing else in flight
            if not self.in_flight:
                unit = heapq.heappop(self.suspects)
                self._send(unit, unit + 1, alone=True)  # nothing in flight: always sent
            return
        while (
            len(self.in_flight) < self.executor.n_workers and self.next_unit < self.config.n_units
        ):
            stop = min(self.next_unit + self._chunk_size(), self.config.n_units)
            if not self._send(self.next_unit, stop, alone=False):
                return
            self.next_unit = stop

    # --- collecting ------------------------------------------------------------------------

    def _collect(self) -> None:
        if not self.in_flight:  # cannot happen while rows are missing; never wait forever
            raise RuntimeError("sweep dispatcher: no chunk in flight but rows missing")
        now = time.monotonic()
        timeout = max(0.0, min(c.deadline for c in self.in_flight.values()) - now)
        done = self.executor.wait(list(self.in_flight), timeout)
        broken = False
        for future in done:
            chunk = self.in_flight.pop(future)
            try:
                rows = future.result()
            except Exception as exc:  # the executor's: a dead worker, a broken pool
                self._failed(chunk, WORKER_DIED, f"{type(exc).__name__}: {exc}")
                broken = broken or self.executor.failure_breaks_all
                continue
            self._finished(chunk, rows)
        overdue = [f for f, c in self.in_flight.items() if c.deadline <= time.monotonic()]
        if overdue or broken:
            self._reset(overdue)

    def _reset(self, overdue: list) -> None:
        """Restart the workers; the overdue chunks timed out, the others are lost with them.

        A chunk lost only because the reset killed it is not at fault: its units run
        alone next without a failure counted.
        """
        lost = dict(self.in_flight)
        self.in_flight.clear()
        self.executor.reset()
        for future, chunk in lost.items():
            if future in overdue:
                message = f"no result within {self.config.unit_timeout_s:g} s per unit"
                self._failed(chunk, TIMEOUT, message)
            else:
                self._suspect(chunk)

    def _finished(self, chunk: _Chunk, rows: list) -> None:
        wall = sum(row.get("wall_time_s") or 0.0 for _, row in rows)
        cost = wall / max(len(rows), 1)
        previous = self.cost_per_unit_s
        self.cost_per_unit_s = (
            cost if previous is None else COST_SMOOTHING * cost + (1.0 - COST_SMOOTHING) * previous
        )
        for number, row in rows:
            failed, first = self.attempts.pop(number, (0, ""))
            self.ready[number] = row | {"attempts": failed + 1, "first_status": first}

    def _suspect(self, chunk: _Chunk) -> None:
        for unit in chunk.units:
            heapq.heappush(self.suspects, unit)

    def _failed(self, chunk: _Chunk, status: str, message: str) -> None:
        """Count a failed start of every unit of ``chunk``; retry each alone, or record it."""
        logger.warning("units %d..%d: %s (%s)", chunk.start, chunk.stop - 1, status, message)
        for unit in chunk.units:
            self.failures += 1
            failed, first = self.attempts.get(unit, (0, ""))
            failed, first = failed + 1, first or status
            if failed < MAX_ATTEMPTS:
                self.attempts[unit] = (failed, first)
                heapq.heappush(self.suspects, unit)
                continue
            self.attempts.pop(unit, None)
            row = failed_row(self.config, unit, status, message)
            self.ready[unit] = row | {"attempts": failed, "first_status": first}


# --- the folder ----------------------------------------------------------------------------


def _resume_compatible(config: SweepConfig, out_dir: Path) -> None:
    """A resume may extend ``sweep.tasks``; any other change of the config is an error."""
    previous = previous_config(out_dir)
    if previous is None:
        return
    copy = out_dir / CONFIG_COPY
    current = tomllib.loads(config.source_text)
    for data in (previous, current):
        if isinstance(data.get("sweep"), dict):
            data["sweep"].pop("tasks", None)
    if previous != current:
        raise ConfigError(
            f"--resume: the config differs from the one the sweep in {out_dir} started with "
            f"({copy}) in more than sweep.tasks; run without --resume to start afresh"
        )


def _done_rows(config: SweepConfig, out_dir: Path, resume: bool) -> int:
    path = out_dir / RUNS_FILE
    if not (resume and path.exists()):
        return 0
    try:
        rows, _ = journal_prefix_length(path, columns(config), config.key, config.n_units)
    except JournalError as exc:
        raise ConfigError(f"--resume: {exc}; run without --resume to start afresh") from None
    return rows


def run_sweep(
    config: SweepConfig,
    out_dir: str | Path,
    *,
    jobs: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    plots: bool | None = None,
    config_path: str | Path | None = None,
    command_line: list[str] | None = None,
    stop_after_rows: int | None = None,
) -> SweepOutcome:
    """Run the sweep's missing units into ``out_dir``, then write the report and plots.

    Everything is validated before the folder is touched (ConfigError); the folder is
    locked for the whole sweep. ``jobs`` is the number of local workers (or of the
    LocalCluster's); with ``scheduler`` the cluster's workers are used instead.
    """
    start = time.perf_counter()
    out_dir = Path(out_dir)
    if jobs < 1:
        raise ConfigError(f"jobs must be >= 1, got {jobs}")
    if executor not in ("local", "dask"):
        raise ConfigError(f"--executor must be local or dask, got {executor!r}")
    check_output_folder(out_dir)
    if resume:
        _resume_compatible(config, out_dir)
        _done_rows(config, out_dir, resume)
    create_folder(out_dir)
    with folder_lock(out_dir):
        if resume:  # again under the lock
            _resume_compatible(config, out_dir)
        done = _done_rows(config, out_dir, resume)
        _write_config_copy(config, config_path, out_dir)
        todo = config.n_units - done
        logger.info("%d units already in %s, %d to run", done, out_dir, todo)
        failures = 0
        with SweepJournal(
            out_dir, columns(config), config.key, config.n_units, resume=resume
        ) as journal:
            if todo:
                runner = make_executor(executor, jobs, todo, scheduler)
                try:
                    with _progress(todo, progress) as bar:
                        bar.set_description("units")
                        dispatcher = _Dispatcher(
                            config, runner, journal, bar, done, stop_after_rows=stop_after_rows
                        )
                        dispatcher.run()
                        failures = dispatcher.failures
                finally:
                    runner.close()
        from .profiles import write_report

        write_report(config, out_dir, plots=config.plots if plots is None else plots)
        wall_time_s = time.perf_counter() - start
        provenance.write_meta(out_dir, command_line=command_line, wall_time_s=wall_time_s)
    return SweepOutcome(out_dir, config.n_units, todo, wall_time_s, failures, *_peak_rss_mb())


def _write_config_copy(config: SweepConfig, config_path, out_dir: Path) -> None:
    if config_path is not None:
        shutil.copyfile(config_path, out_dir / CONFIG_COPY)
    else:
        (out_dir / CONFIG_COPY).write_text(config.source_text, encoding="utf-8")
