"""Workers pin CasADi's OpenBLAS to one thread, so rows do not depend on the machine."""

from __future__ import annotations

import subprocess
import sys

import pytest

from experiments.blas_threads import casadi_blas_threads
from experiments.workers import process_pool

pytest.importorskip("casadi")


def _run(code: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    return out.stdout.strip()


def _casadi_blas_threads_in_worker() -> int | None:
    import casadi  # noqa: F401  (loads CasADi's OpenBLAS, if it was not)

    return casadi_blas_threads()


def test_pin_after_casadi_is_loaded():
    code = (
        "import casadi\n"
        "from experiments.blas_threads import casadi_blas_threads, pin_blas_threads\n"
        "pin_blas_threads()\n"
        "print(casadi_blas_threads())\n"
    )
    assert _run(code) == "1"


def test_pin_before_casadi_is_loaded():
    code = (
        "import os\n"
        "os.environ.pop('OPENBLAS_NUM_THREADS', None)\n"
        "from experiments.blas_threads import casadi_blas_threads, pin_blas_threads\n"
        "pin_blas_threads()\n"
        "assert casadi_blas_threads() is None  # not loaded yet\n"
        "import casadi\n"
        "print(casadi_blas_threads())\n"
    )
    assert _run(code) == "1"


def test_local_pool_workers_run_casadi_on_one_blas_thread():
    pool = process_pool(1)
    try:
        assert pool.submit(_casadi_blas_threads_in_worker).result(timeout=120) == 1
    finally:
        pool.shutdown()


def test_pin_is_idempotent_and_takes_a_count():
    code = (
        "import casadi\n"
        "from experiments.blas_threads import casadi_blas_threads, pin_blas_threads\n"
        "pin_blas_threads(2); a = casadi_blas_threads()\n"
        "pin_blas_threads(); pin_blas_threads(); print(a, casadi_blas_threads())\n"
    )
    assert _run(code) == "2 1"


def test_ipopt_unit_in_a_worker_equals_its_run_on_one_blas_thread(tmp_path):
    # The sweep unit where two threads and one thread take different IPOPT paths
    # (98 against 135 iterations, the same certified total): a pool worker must give the
    # one-thread row, whatever this machine's core count.
    from test_sweep import PSO, sweep_text

    from experiments.sweep_units import run_chunk

    text = sweep_text(
        tasks=3, solvers=PSO + "\n[solvers.ipopt]\nn_random_starts = 0\nmax_rounds = 6\nseeds = 1\n"
    )
    code = (
        "import os, sys, json\n"
        "os.environ['OPENBLAS_NUM_THREADS'] = '1'\n"
        "from experiments.sweep_units import unit_row\n"
        f"row = unit_row({text!r}, 3)\n"
        "print(json.dumps([row['solver'], row['n_iterations'], row['total_time_s']]))\n"
    )
    import json

    alone = json.loads(_run(code))
    pool = process_pool(1)
    try:
        [(_, row)] = pool.submit(run_chunk, text, 3, 4).result(timeout=300)
    finally:
        pool.shutdown()
    assert alone[0] == "ipopt" and row["solver"] == "ipopt"
    assert [row["n_iterations"], row["total_time_s"]] == alone[1:]
