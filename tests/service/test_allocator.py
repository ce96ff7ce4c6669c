"""glibc malloc thresholds (service/allocator.py): they take effect, and bad values are refused."""

from __future__ import annotations

import platform
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from service.allocator import raise_malloc_thresholds
from service.settings import Settings

GLIBC = platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"

#: Run in a fresh interpreter (the thresholds are per process): how many blocks glibc serves
#: by mmap after a 4 MiB allocation, before and after raising the thresholds.
PROBE = textwrap.dedent("""
    import ctypes, sys

    class MallInfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]

    libc = ctypes.CDLL(None)
    libc.mallinfo2.restype = MallInfo2

    def mmapped_blocks_with(size):
        buffer = ctypes.create_string_buffer(size)
        blocks = libc.mallinfo2().hblks
        del buffer
        return blocks

    before = mmapped_blocks_with(0)
    default = mmapped_blocks_with(4 << 20) - before
    from service.allocator import raise_malloc_thresholds
    assert raise_malloc_thresholds(32)
    raised = mmapped_blocks_with(4 << 20) - before
    print(default, raised)
""")


@pytest.mark.skipif(not GLIBC, reason="glibc's mallopt and mallinfo2")
def test_raised_thresholds_keep_a_4_mib_block_in_the_heap():
    result = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                            check=True, cwd=Path(__file__).parents[2])
    default, raised = map(int, result.stdout.split())
    assert default == 1  # glibc's default: a block of this size is its own mapping
    assert raised == 0  # raised: it comes from the heap and stays for reuse


@pytest.mark.parametrize("mib", [-1, 33])
def test_bad_thresholds_are_refused(mib):
    with pytest.raises(ValueError, match="malloc_mmap_threshold_mib"):
        Settings(malloc_mmap_threshold_mib=mib)
    if mib > 0:
        with pytest.raises(ValueError, match="between 1 and 32"):
            raise_malloc_thresholds(mib)
