"""glibc malloc thresholds for the serving process.

A 1000-agent batch allocates and frees arrays of 0.1 to 3 MB by the hundred: the IMM's
component arrays, the engine's inputs and outputs, the response bytes. glibc hands each block
above its mmap threshold (128 KiB at start) a fresh ``mmap`` and unmaps it on ``free``, and it
gives a freed heap top above 128 KiB back to the kernel; either way the next array of that
size page-faults its memory in again, a page at a time. Raising both thresholds keeps that
memory in the process for reuse (docs/benchmarks.md: one IMM cycle of 1000 tracks × 9 modes
7.1 to 7.8 → 4.1 ms; /v1/batch with two requests in flight 9,687 → 10,266 agent-horizons/s).

The cost is memory kept after a peak: glibc applies the trim threshold to each malloc arena
(the main thread's and each thread's), so up to that much per arena can stay mapped, and
blocks below the mmap threshold come from the heaps, where they can fragment them.

Settings an operator made through glibc's own environment variables (``MALLOC_*_``, or
``glibc.malloc`` tunables in ``GLIBC_TUNABLES``) are left as they are.
"""

from __future__ import annotations

import ctypes
import os
import platform

#: mallopt parameters (glibc's malloc.h).
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3

#: glibc caps the mmap threshold at 32 MiB on 64-bit builds (HEAP_MAX_SIZE / 2).
MAX_MMAP_THRESHOLD_MIB = 32

_BYTES_PER_MIB = 1024 * 1024


def _operator_settings() -> str | None:
    """The environment variables through which someone already tuned glibc's malloc."""
    named = [k for k in os.environ if k.startswith("MALLOC_") and k.endswith("_")]
    if "glibc.malloc" in os.environ.get("GLIBC_TUNABLES", ""):
        named.append("GLIBC_TUNABLES")
    return ", ".join(sorted(named)) or None


def raise_malloc_thresholds(mmap_threshold_mib: int) -> str | None:
    """Set glibc's mmap threshold to ``mmap_threshold_mib`` MiB and its trim threshold to
    twice that.

    Returns:
        None once set; else why nothing changed (not glibc, the environment already tunes
        malloc, or glibc refused the value).

    Raises:
        ValueError: a threshold outside 1..MAX_MMAP_THRESHOLD_MIB.
    """
    if not 1 <= mmap_threshold_mib <= MAX_MMAP_THRESHOLD_MIB:
        raise ValueError(f"malloc mmap threshold {mmap_threshold_mib} MiB: between 1 and "
                         f"{MAX_MMAP_THRESHOLD_MIB}")
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return "the C library is not glibc"
    if named := _operator_settings():
        return f"the environment already tunes malloc ({named})"
    mallopt = ctypes.CDLL(None).mallopt  # the C library this process runs on
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    if not mallopt(M_MMAP_THRESHOLD, mmap_threshold_mib * _BYTES_PER_MIB):
        return f"glibc refused an mmap threshold of {mmap_threshold_mib} MiB"
    if not mallopt(M_TRIM_THRESHOLD, 2 * mmap_threshold_mib * _BYTES_PER_MIB):
        return f"glibc refused a trim threshold of {2 * mmap_threshold_mib} MiB"
    return None
