"""glibc malloc thresholds for the serving process.

A 1000-agent batch allocates and frees arrays of 0.1 to 3 MB by the hundred: the IMM's
component arrays, the engine's inputs and outputs, the response bytes. glibc hands each block
above its mmap threshold (128 KiB at start) a fresh ``mmap`` and unmaps it on ``free``, and it
gives a freed heap top above 128 KiB back to the kernel; either way the next array of that
size page-faults its memory in again, a page at a time. Raising both thresholds keeps that
memory in the process for reuse. Measured on 2 cores (docs/benchmarks.md): one IMM cycle of
1000 tracks × 9 modes went from 7.8 to 4.1 ms, the whole /v1/batch of 1000 agents from 81 to
74 ms of serving work.

The cost is memory the process keeps after a peak: at most the trim threshold above what it
uses, and blocks below the mmap threshold come from the heap, where they can fragment it.
"""

from __future__ import annotations

import ctypes
import platform

#: mallopt parameters (glibc's malloc.h).
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3

#: glibc caps the mmap threshold at 32 MiB on 64-bit builds (HEAP_MAX_SIZE / 2).
MAX_MMAP_THRESHOLD_MIB = 32


def raise_malloc_thresholds(mmap_threshold_mib: int) -> bool:
    """Set glibc's mmap threshold to ``mmap_threshold_mib`` MiB and its trim threshold to
    twice that; False (and nothing changed) where the C library is not glibc or refuses.

    Raises:
        ValueError: a threshold outside 1..MAX_MMAP_THRESHOLD_MIB.
    """
    if not 1 <= mmap_threshold_mib <= MAX_MMAP_THRESHOLD_MIB:
        raise ValueError(f"malloc mmap threshold {mmap_threshold_mib} MiB: between 1 and "
                         f"{MAX_MMAP_THRESHOLD_MIB}")
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    mallopt = ctypes.CDLL(None).mallopt  # the C library this process runs on
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    mib = 1024 * 1024
    return bool(mallopt(M_MMAP_THRESHOLD, mmap_threshold_mib * mib)
                and mallopt(M_TRIM_THRESHOLD, 2 * mmap_threshold_mib * mib))
