"""Worker processes that never outlive the run that started them.

A ``delta-ocp run`` killed with SIGKILL cannot stop its workers itself, so each
worker watches its parent: on Linux the kernel sends it SIGKILL when the parent
dies (``prctl(PR_SET_PDEATHSIG)``), and everywhere a watchdog thread exits it
once ``os.getppid()`` changes (the orphan was re-parented). Workers ignore
SIGINT (a Ctrl-C in the terminal reaches the whole process group; the parent
alone decides to stop) and take SIGTERM's default action; the parent ends them
when it is interrupted (:func:`worker_pool`).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

from delta_ocp._logging import get_logger

from .blas_threads import pin_blas_threads

__all__ = [
    "MAX_JOBS_PER_CORE",
    "completed",
    "effective_jobs",
    "end_workers",
    "process_pool",
    "worker_pool",
]

logger = get_logger(__name__)

#: ``--jobs`` is capped at this many workers per core: more only costs memory and forks.
MAX_JOBS_PER_CORE = 4
PARENT_POLL_S = 0.5
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def effective_jobs(requested: int, n_tasks: int, *, what: str = "runs") -> int:
    """Return the worker count for ``n_tasks`` tasks: ``requested``, capped (one log line)."""
    core_limit = MAX_JOBS_PER_CORE * (os.cpu_count() or 1)
    jobs = max(1, min(requested, n_tasks, core_limit))
    if requested > core_limit and jobs == core_limit:
        logger.warning(
            "--jobs %d capped at %d (%d x %d cores)",
            requested,
            jobs,
            MAX_JOBS_PER_CORE,
            os.cpu_count() or 1,
        )
    elif jobs < requested:
        logger.info("--jobs %d capped at %d: only %d %s to do", requested, jobs, n_tasks, what)
    return jobs


def _die_with_parent_linux() -> None:
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no libc prctl (e.g. musl oddities): the watchdog remains
        pass


def _watch_parent(parent_pid: int) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)  # orphaned: nobody reads our result, stop computing
        time.sleep(PARENT_POLL_S)


def _init_worker(parent_pid: int, plotting: bool) -> None:
    """Pool initializer: tie the worker's life to ``parent_pid``; set up plotting."""
    _die_with_parent_linux()
    # The parent may have died before prctl took effect: check once by hand.
    if os.getppid() != parent_pid:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a forked worker inherits the parent's handler
    pin_blas_threads()  # rows independent of the machine's cores (see .blas_threads)
    if plotting:
        import matplotlib

        matplotlib.use("Agg")  # files only: never a window, works without a display


def _context():
    # fork is fast and inherits the imports; elsewhere spawn. Both make the worker a direct
    # child, which the parent-death watch relies on (forkserver would not).
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def _end_workers(pool: ProcessPoolExecutor) -> None:
    # The executor has no public way to stop running tasks before Python 3.14
    # (terminate_workers); their results would be dropped anyway.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        with contextlib.suppress(Exception):
            process.kill()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=5.0)
    # A worker killed while it wrote its result leaves half a message in the result pipe,
    # and the pool's manager thread then waits in recv() for the rest for ever, so the
    # shutdown that joins it never returns (seen: 1 SIGTERM in about 40 hung `delta-ocp
    # run` under load). The parent never writes to that pipe; with every worker gone,
    # closing its own write end ends the pipe, the read fails and the thread finishes.
    writer = getattr(getattr(pool, "_result_queue", None), "_writer", None)
    if writer is not None:
        with contextlib.suppress(Exception):
            writer.close()


def process_pool(jobs: int, *, plotting: bool = False) -> ProcessPoolExecutor:
    """Return a pool of ``jobs`` parent-bound worker processes (even for ``jobs == 1``).

    The caller shuts it down (:func:`end_workers` first to stop running tasks at once).
    """
    return ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=_context(),
        initializer=_init_worker,
        initargs=(os.getpid(), plotting),
    )


def end_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's worker processes now (their running tasks are lost)."""
    _end_workers(pool)


@contextlib.contextmanager
def worker_pool(jobs: int, *, plotting: bool = False) -> Iterator[ProcessPoolExecutor | None]:
    """Yield a pool of ``jobs`` parent-bound workers, or None for ``jobs <= 1`` (in-process).

    On an exception (an interrupt included) the queued tasks are dropped and the running
    workers killed, so the stop is immediate; their unfinished runs are redone on resume.
    """
    if jobs <= 1:
        yield None
        return
    pool = ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=_context(),
        initializer=_init_worker,
        initargs=(os.getpid(), plotting),
    )
    try:
        yield pool
    except BaseException:
        _end_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def completed(pool: ProcessPoolExecutor | None, function: Callable, items: Iterable) -> Iterator:
    """Yield ``function(item)`` for every item as each finishes (in-process if ``pool`` is None)."""
    if pool is None:
        for item in items:
            yield function(item)
        return
    pending: set[Future] = {pool.submit(function, item) for item in items}
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for future in done:
            yield future.result()
