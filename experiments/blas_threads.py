"""One BLAS thread for CasADi in every worker, so that rows do not depend on the machine.

IPOPT's linear solver (MUMPS) runs its dense kernels on the OpenBLAS that CasADi bundles
(``libcasadi-tp-openblas``). The number of threads it splits them over changes the
rounding, and with it IPOPT's iterates: on a task of a small sweep, IPOPT took 98
iterations with two threads and 135 with one, for the same certified total. That
library starts as many threads as the machine has cores (or ``OPENBLAS_NUM_THREADS``
when it loads), and Dask's nanny sets that variable to 1 for its workers. So without
a pin, the same config and seed gave other iteration counts on a Dask cluster than in
the local pool, and would on a machine with another number of cores.

:func:`pin_blas_threads` fixes it at one thread in the process it runs in: the local
pool's initializer and every sweep chunk (a Dask worker is no child of the CLI) call
it, and so does the test session (``tests/conftest.py``). The library itself
(``delta_ocp.solve`` in a user's program) leaves the threads as they are.

The pin must come before that OpenBLAS first runs threaded: after it has, setting one
thread reports one but does not give the one-thread path back (measured: the same
143 evaluations as with two). ``delta-ocp`` never runs CasADi in the parent before it
forks its workers, so they pin a fresh library. A program that solves with IPOPT and
then calls the runner in the same process gets workers that inherit the used library,
and its rows may report other iteration counts than the CLI's (the same certified
totals).
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys

__all__ = ["WORKER_BLAS_THREADS", "casadi_blas_threads", "pin_blas_threads"]

#: Threads of CasADi's OpenBLAS in every worker (the parallelism is across workers).
WORKER_BLAS_THREADS = 1


def _casadi_openblas():
    """CasADi's bundled OpenBLAS if casadi is loaded and ships one, else None."""
    casadi = sys.modules.get("casadi")
    if casadi is None or not getattr(casadi, "__file__", None):
        return None
    pattern = os.path.join(os.path.dirname(casadi.__file__), "libcasadi-tp-openblas*")
    for path in sorted(glob.glob(pattern)):
        try:
            library = ctypes.CDLL(path)  # already loaded by casadi: this only finds it
        except OSError:
            continue
        if hasattr(library, "openblas_set_num_threads"):
            return library
    return None


def casadi_blas_threads() -> int | None:
    """The thread count of CasADi's OpenBLAS, or None if it is not loaded (or not found)."""
    library = _casadi_openblas()
    return None if library is None else int(library.openblas_get_num_threads())


def pin_blas_threads(threads: int = WORKER_BLAS_THREADS) -> None:
    """Make CasADi's OpenBLAS use ``threads`` threads in this process, now or when it loads.

    Before casadi is imported, ``OPENBLAS_NUM_THREADS`` (which that library reads when
    it loads) is set; after, its ``openblas_set_num_threads`` is called. NumPy's own
    OpenBLAS is loaded already and keeps its threads: it does not change the rows.
    """
    os.environ["OPENBLAS_NUM_THREADS"] = str(int(threads))
    library = _casadi_openblas()
    if library is not None:
        library.openblas_set_num_threads(int(threads))
