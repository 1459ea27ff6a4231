"""Process-wide malloc settings for the processes that run simulations (``raildyn`` and the workers).

A run allocates its series afresh: a 300 s linear run at 200 Hz makes about 30 MB of arrays of 0.5-17 MB
each. glibc serves allocations above its mmap threshold (128 kB at first, adjusted upwards only after
such a block is freed) from fresh mappings and returns freed heap above 128 kB to the system, so each
array is faulted in page by page, zeroed by the kernel, on its first write. On the development VM those
faults cost a third of a 300 s linear run (measured with ``bench/bench_core.py``: 5200-5900 x real time
without, 7500-8600 x with). Keeping large blocks in the heap and freed memory in the process lets the
next array reuse pages that are already mapped.

Only the command line and the worker processes call ``keep_freed_memory``: a library that changes its
host's allocator policy on import would surprise it. Work horses are forked per job and exit after it,
so what a run leaves in the heap goes back to the system with them.
"""

from __future__ import annotations

import ctypes
import sys

#: glibc's mallopt parameters (malloc.h)
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
#: glibc's largest mmap threshold on 64-bit systems (DEFAULT_MMAP_THRESHOLD_MAX, mallopt(3)): arrays up to
#: this size come from the heap
MMAP_THRESHOLD = 32 * 1024 * 1024
#: freed memory kept at the top of the heap before it is returned to the system
TRIM_THRESHOLD = 512 * 1024 * 1024


def keep_freed_memory() -> bool:
    """Serve arrays up to 32 MB from the heap and keep up to 512 MB of freed memory in the process (glibc
    only); returns whether the allocator took both settings."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
