"""Keep freed memory mapped: glibc's malloc tuned for swarms of mid-size arrays.

A swarm's evaluation allocates and frees NumPy temporaries of 0.1-2 MB every
iteration. glibc's default thresholds (dynamic, starting at 128 KiB for mmap and
twice that for trimming the heap) can give such memory back to the kernel at every
free, and the next iteration then faults every page in again: about 99,000 page
faults in one 30-seed run of the paper's improved PSO, 0.10-0.16 s of system time
out of 0.41 s on a 2-core virtual machine (``benchmarks/bench_pso_seeds.py``
measures it). With fixed thresholds, 16 MiB for mmap and 64 MiB for trimming, the
pages stay mapped and the run faults about 120 times. The numbers computed do not
change, only where the memory comes from.

The setting is process-wide, so a library must not make it behind its user's back:
:func:`keep_freed_memory` is explicit. The ``delta-ocp run`` and ``sweep`` commands
call it at start and in every worker process they start. Set
``DELTA_OCP_KEEP_FREED_MEMORY=0`` to keep the allocator's defaults. Where the C
library has no ``mallopt`` (macOS, Windows), or refuses the setting, nothing changes
and the function returns False.
"""

from __future__ import annotations

import ctypes
import os
import sys
from functools import cache

__all__ = [
    "DISABLE_ENV",
    "MMAP_THRESHOLD_BYTES",
    "TRIM_THRESHOLD_BYTES",
    "keep_freed_memory",
]

#: Environment variable: "0", "false", "no" or "off" keeps the allocator's defaults.
DISABLE_ENV = "DELTA_OCP_KEEP_FREED_MEMORY"
#: Blocks below this come from the heap, not from a fresh mmap (glibc caps it at 32 MiB).
MMAP_THRESHOLD_BYTES = 16 << 20
#: Free memory at the top of the heap is given back to the kernel only beyond this.
TRIM_THRESHOLD_BYTES = 64 << 20
_M_TRIM_THRESHOLD = -1  # <malloc.h>
_M_MMAP_THRESHOLD = -3


def _disabled() -> bool:
    return os.environ.get(DISABLE_ENV, "").strip().lower() in {"0", "false", "no", "off"}


@cache
def _mallopt():
    """The C library's mallopt(int, int) -> int, or None where there is none."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        function = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return None
    function.argtypes = (ctypes.c_int, ctypes.c_int)
    function.restype = ctypes.c_int
    return function


def keep_freed_memory() -> bool:
    """Fix glibc's mmap and trim thresholds (see the module doc); return True if set.

    Idempotent; False when ``DELTA_OCP_KEEP_FREED_MEMORY`` disables it or the C library
    has no ``mallopt`` (then the allocator is left as it was).
    """
    mallopt = None if _disabled() else _mallopt()
    if mallopt is None:
        return False
    # mallopt returns 1 on success, 0 on error (e.g. a value above glibc's cap).
    mmap_set = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
    trim_set = mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
    return mmap_set and trim_set
