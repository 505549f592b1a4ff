"""Where a sweep's chunks run: a local process pool, or a Dask distributed cluster.

Both offer the same four operations to the sweep's dispatcher (``submit``, ``wait``,
``reset``, ``close``) and report ``n_workers``; neither decides anything about
failures, which the dispatcher handles the same way for both
(:mod:`experiments.sweep`).

- :class:`LocalExecutor`: parent-bound worker processes (:mod:`experiments.workers`),
  also for one job, so a unit can be timed out and a dying solve never takes the
  sweep down. A worker that dies breaks the whole pool (``concurrent.futures``), so
  every chunk in flight fails with it and ``reset`` starts a fresh pool.
- :class:`DaskExecutor`: ``dask.distributed`` (optional extra ``distributed``) on a
  scheduler at ``address`` or on a ``LocalCluster`` of ``jobs`` single-threaded worker
  processes on the loopback interface. A worker that dies fails only its own tasks; the
  local cluster's scheduler is told not to retry them itself (``allowed-failures`` 0),
  so the dispatcher's one retry is the only one.
"""

from __future__ import annotations

import concurrent.futures
import logging
from collections.abc import Callable, Collection

from delta_ocp._logging import get_logger

from .config import ConfigError
from .workers import effective_jobs, end_workers, process_pool

__all__ = ["DaskExecutor", "LocalExecutor", "make_executor"]

logger = get_logger(__name__)

#: How long a sweep waits for the first worker of an external Dask scheduler.
DASK_WORKER_WAIT_S = 60.0


class LocalExecutor:
    """A pool of ``jobs`` parent-bound worker processes."""

    kind = "local"
    #: A dead worker breaks every future of the pool (concurrent.futures semantics).
    failure_breaks_all = True

    def __init__(self, jobs: int) -> None:
        self.n_workers = jobs
        self._pool = process_pool(jobs)

    def submit(self, function: Callable, *args):
        """Start ``function(*args)`` on a worker; return its future."""
        return self._pool.submit(function, *args)

    def wait(self, futures: Collection, timeout: float | None) -> set:
        """Return the futures done within ``timeout`` seconds (at least one, unless it ran out)."""
        done, _ = concurrent.futures.wait(
            futures, timeout=timeout, return_when=concurrent.futures.FIRST_COMPLETED
        )
        return done

    def reset(self) -> None:
        """Kill every worker (their chunks are lost) and start a fresh pool."""
        self._shutdown()
        self._pool = process_pool(self.n_workers)

    def close(self) -> None:
        """Stop the pool (kills the workers: a closed sweep wants no result any more)."""
        self._shutdown()

    def _shutdown(self) -> None:
        end_workers(self._pool)
        self._pool.shutdown(wait=True, cancel_futures=True)


def _import_distributed():
    try:
        import dask
        import distributed
    except ImportError:
        raise ConfigError(
            '--executor dask needs dask.distributed: pip install "delta-ocp[distributed]"'
        ) from None
    return dask, distributed


class DaskExecutor:
    """Chunks on a Dask distributed cluster (a scheduler address, or a LocalCluster)."""

    kind = "dask"
    failure_breaks_all = False

    def __init__(self, jobs: int, address: str | None = None) -> None:
        dask, distributed = _import_distributed()
        self._distributed = distributed
        self._cluster = None
        if address is None:
            # The dispatcher retries a unit once itself; the scheduler must not retry too.
            with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
                self._cluster = distributed.LocalCluster(
                    n_workers=jobs,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            # The default client: distributed.wait looks it up (this process owns it for the sweep).
            self._client = distributed.Client(self._cluster, set_as_default=True)
        else:
            try:
                self._client = distributed.Client(
                    address, set_as_default=True, timeout=DASK_WORKER_WAIT_S
                )
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"--scheduler {address!r}: cannot connect ({exc})") from None
            self._client.wait_for_workers(1, timeout=DASK_WORKER_WAIT_S)
        self.n_workers = max(1, sum(self._client.nthreads().values()))

    def submit(self, function: Callable, *args):
        """Start ``function(*args)`` on a worker (never cached: ``pure=False``)."""
        return self._client.submit(function, *args, pure=False)

    def wait(self, futures: Collection, timeout: float | None) -> set:
        """Return the futures done within ``timeout`` seconds."""
        try:
            done, _ = self._distributed.wait(
                list(futures), timeout=timeout, return_when="FIRST_COMPLETED"
            )
        except TimeoutError:
            return set()
        return set(done)

    def reset(self) -> None:
        """Restart every worker (ends a hung solve; the chunks in flight are lost)."""
        self._client.restart(wait_for_workers=True)
        self.n_workers = max(1, sum(self._client.nthreads().values()))

    def close(self) -> None:
        """Disconnect; a LocalCluster of our own is shut down."""
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(kind: str, jobs: int, n_units: int, scheduler: str | None = None):
    """Return the executor of ``--executor kind`` (a ``--scheduler`` address implies dask)."""
    if scheduler is not None:
        return DaskExecutor(jobs, scheduler)
    jobs = effective_jobs(jobs, max(n_units, 1), what="work units")
    if kind == "dask":
        return DaskExecutor(jobs)
    if kind == "local":
        return LocalExecutor(jobs)
    raise ConfigError(f"--executor must be local or dask, got {kind!r}")
