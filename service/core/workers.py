"""The worker threads requests' CPU work runs on, off the event loop: one pool for small
requests and one for large ones, so that a planner's snapshot never queues behind a batch
being parsed, estimated and answered; a small request's short steps may instead run on the
loop's thread (``on_loop``), and large objects are freed here (``release``). (The engine's
calls are the scheduler's, service/core/engine_scheduler.py, whose bulk lane runs at a lower OS
priority; this pool does not: its threads hold the GIL most of the time, and one the OS put
aside while holding it would keep every other thread waiting.)"""

from __future__ import annotations

import asyncio
import functools
import logging
import os
import platform
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

logger = logging.getLogger(__name__)
Result = TypeVar("Result")

#: OS priority of the engine's bulk lane, above the others' 0 (Linux: per thread).
BULK_NICE = 10
#: A request body larger than this is a large request's: parsed on the bulk pool [bytes].
BULK_BODY_BYTES = 64 * 1024
#: Threads of each pool: enough that a small request's work never queues behind a few large
#: ones', few enough that large ones share two cores without thrashing.
SMALL_THREADS, BULK_THREADS = 4, 2


def lower_this_threads_priority() -> None:
    """Run the calling thread at nice +``BULK_NICE`` (Linux schedules threads as tasks; other
    systems: left as it is)."""
    if platform.system() != "Linux":
        return
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), BULK_NICE)
    except OSError as error:
        logger.info("a bulk thread left at its priority: %s", error)


class Workers:
    """The two pools (created on first use, shut down by :meth:`close`). Their threads run
    where the event loop's thread, which starts them, may run (every CPU but the latency
    lane's when pinned): they hold the GIL most of the time, and let onto the latency lane's
    CPU too they took it from the loop more often (a snapshot's p99 under the largest
    requests 38 → 113 ms; docs/benchmarks.md)."""

    def __init__(self) -> None:
        self._small: ThreadPoolExecutor | None = None
        self._bulk: ThreadPoolExecutor | None = None

    def pool(self, bulk: bool) -> ThreadPoolExecutor:
        if bulk:
            if self._bulk is None:
                self._bulk = ThreadPoolExecutor(BULK_THREADS, thread_name_prefix="service-bulk")
            return self._bulk
        if self._small is None:
            self._small = ThreadPoolExecutor(SMALL_THREADS, thread_name_prefix="service-cpu")
        return self._small

    async def run(self, call: Callable[..., Result], *args: Any, bulk: bool = False,
                  on_loop: bool = False) -> Result:
        """``call(*args)`` on a worker thread (of the large requests' pool if ``bulk``), or,
        with ``on_loop`` and not ``bulk``, here on the event loop's thread: for the steps of a
        small request (about a millisecond each: a snapshot's check, tracker update and
        answer), since a hop to a thread and back costs two GIL hand-offs that each wait
        behind the large requests' threads (a 20-agent snapshot's p99 under the largest
        requests: 56-65 ms through threads, 34-38 on the loop; docs/benchmarks.md)."""
        if on_loop and not bulk:
            return call(*args)
        return await asyncio.get_running_loop().run_in_executor(
            self.pool(bulk), functools.partial(call, *args))

    def release(self, holder: list[Any]) -> None:
        """Drop what ``holder`` holds on a large requests' worker thread, not here: freeing a
        largest request's body or answer (a few hundred thousand Python objects) costs the
        thread that does it 15-20 ms. The caller keeps no other reference: whoever empties the
        list frees its contents, and that is the worker."""
        if holder:
            self.pool(True).submit(holder.clear)

    def close(self) -> None:
        for pool in (self._small, self._bulk):
            if pool is not None:
                pool.shutdown(wait=False)
        self._small = self._bulk = None
