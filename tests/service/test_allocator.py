"""glibc malloc thresholds (service/core/allocator.py): they take effect, an operator's own malloc
settings are left alone, and bad values are refused."""

from __future__ import annotations

import ctypes
import os
import platform
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from service.core.allocator import raise_malloc_thresholds
from service.core.settings import Settings

ROOT = Path(__file__).parents[2]


def _has_mallinfo2() -> bool:
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    return hasattr(ctypes.CDLL(None), "mallinfo2")  # glibc >= 2.33


#: Run in a fresh interpreter (glibc raises its mmap threshold by itself once a mapped block
#: is freed, so the first large allocation of a process is the only fair probe): how many
#: more blocks glibc serves by mmap while a 4 MiB buffer lives, after raising the thresholds
#: or not (argv[1]), and what raise_malloc_thresholds said.
PROBE = textwrap.dedent("""
    import ctypes, sys

    class MallInfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]

    libc = ctypes.CDLL(None)
    libc.mallinfo2.restype = MallInfo2
    why = "not asked"
    if sys.argv[1] == "raised":
        from service.core.allocator import raise_malloc_thresholds
        why = raise_malloc_thresholds(32)
    before = libc.mallinfo2().hblks
    buffer = ctypes.create_string_buffer(4 << 20)
    print(libc.mallinfo2().hblks - before, why)
""")


def probe(mode: str, **env: str) -> tuple[int, str]:
    clean = {k: v for k, v in os.environ.items()
             if not (k.startswith("MALLOC_") or k in ("GLIBC_TUNABLES", "LD_PRELOAD"))}
    result = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True,
                            text=True, check=True, cwd=ROOT, env={**clean, **env})
    blocks, why = result.stdout.split(" ", 1)
    return int(blocks), why.strip()


@pytest.mark.skipif(not _has_mallinfo2(), reason="glibc >= 2.33 (mallopt and mallinfo2)")
def test_raised_thresholds_keep_a_4_mib_block_in_the_heap():
    assert probe("default") == (1, "not asked")  # glibc's default: its own mapping
    assert probe("raised") == (0, "None")  # raised: it comes from the heap, kept for reuse


@pytest.mark.skipif(not _has_mallinfo2(), reason="glibc >= 2.33 (mallopt and mallinfo2)")
def test_an_operators_malloc_settings_are_left_alone():
    blocks, why = probe("raised", MALLOC_MMAP_THRESHOLD_="262144")
    assert blocks == 1  # the operator's 256 KiB threshold still holds
    assert why == "the environment already tunes malloc (MALLOC_MMAP_THRESHOLD_)"


@pytest.mark.parametrize("mib", [-1, 33])
def test_bad_thresholds_are_refused(mib):
    with pytest.raises(ValueError, match="malloc_mmap_threshold_mib"):
        Settings(malloc_mmap_threshold_mib=mib)
    if mib > 0:
        with pytest.raises(ValueError, match="between 1 and 32"):
            raise_malloc_thresholds(mib)
