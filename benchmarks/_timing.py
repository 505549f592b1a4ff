"""Shared timing helper for the benchmark scripts (not part of the package)."""

from __future__ import annotations

import os
import platform
import time

import numpy as np


def machine() -> str:
    """Return a one-line description of this machine and the NumPy in use."""
    return (
        f"cpu_count={os.cpu_count()} numpy={np.__version__} "
        f"python={platform.python_version()} {platform.machine()}"
    )


def timeit(func, *, repeats: int = 7, min_time_s: float = 0.2) -> tuple[float, float]:
    """Return (median, min) seconds per call of ``func()`` over ``repeats`` timed runs.

    Each run loops ``func`` enough times to last about ``min_time_s / repeats``.
    """
    func()  # warm caches (lru_caches, knot constants, CasADi JIT-free setup)
    start = time.perf_counter()
    func()
    once = max(time.perf_counter() - start, 1e-7)
    number = max(1, int(min_time_s / repeats / once))
    per_call = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            func()
        per_call.append((time.perf_counter() - start) / number)
    return float(np.median(per_call)), float(np.min(per_call))
