"""The interpreter's settings for serving, so that no thread holds the GIL long enough to keep
the event loop's thread from answering (``/healthz`` within 100 ms under the largest requests,
docs/benchmarks.md).

- The cyclic garbage collector: a full collection walks every tracked object, and a maximal
  body leaves 150,000 lists alive while it is validated; with CPython's thresholds (700, 10,
  10) such collections came every few hundred milliseconds under load and each held the GIL up
  to 200 ms (measured on this machine). Here the heap the service starts with is collected
  once and frozen (never walked again), and the thresholds are raised: the youngest
  generation is collected every ``GC_THRESHOLDS[0]`` net allocations (at most 16 ms measured),
  the older ones rarely. Reference counting still frees what requests leave (their objects
  are not cyclic); the load test holds memory flat with these settings.
- The GIL switch interval: a thread that wants the GIL asks the holder to drop it after this
  long (CPython's default, 5 ms, let four busy worker threads keep the loop's thread waiting
  up to 20 ms at a time).
"""

from __future__ import annotations

import gc
import sys

#: Net allocations between two collections of the youngest generation, then collections of
#: each generation between two of the next.
GC_THRESHOLDS = (25_000, 100, 1_000)
#: [s]
SWITCH_INTERVAL_S = 0.001


def tune_for_serving() -> None:
    """Collect and freeze the start-up heap, raise the collector's thresholds and shorten the
    GIL switch interval (process-wide: call once, when the server starts)."""
    gc.collect()
    gc.freeze()
    gc.set_threshold(*GC_THRESHOLDS)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
