"""Dynamic batching of engine calls: the scenes of requests that arrive together run as one
engine call.

ONNX Runtime's cost here is mostly per graph node, not per agent (a 3-agent scene takes 3.6 ms
in the fast graph, 100 such scenes in one call about 15 ms), so under load the scenes of many
concurrent requests are far cheaper together than one by one. One worker thread takes every
request waiting when it becomes free and runs them in one ``Engine.predict`` (per module mask);
a request that finds the worker idle runs at once, so batching adds no wait when the service
is quiet.
"""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from sfmgnet.cpus import set_thread_cpus
from sfmgnet.engine import SceneInput, ScenePrediction

logger = logging.getLogger(__name__)


class Predictor(Protocol):
    def predict(self, scenes: Sequence[SceneInput], module_mask: Sequence[float]
                ) -> list[ScenePrediction]: ...


@dataclass
class _Request:
    scenes: list[SceneInput]
    module_mask: tuple[float, ...]
    future: asyncio.Future
    loop: asyncio.AbstractEventLoop


class EngineBatcher:
    """Runs the engine calls of concurrent requests together, on one worker thread.

    Args:
        engine: anything with ``predict(scenes, module_mask)`` (the ONNX engine).
        max_scenes: scenes per engine call at most (a batch larger than this still runs, alone).
        on_call: called after every engine call with (seconds, scenes, requests), for metrics.
        cpus: the CPUs the worker thread runs on (None: any); see ``Settings.engine_cpu``.
    """

    def __init__(self, engine: Predictor, max_scenes: int = 1024,
                 on_call: Callable[[float, int, int], None] | None = None,
                 cpus: frozenset[int] | None = None) -> None:
        self.engine, self.max_scenes, self.on_call = engine, max_scenes, on_call
        self.cpus = cpus
        self._queue: queue.SimpleQueue[_Request | None] = queue.SimpleQueue()
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="engine-batcher", daemon=True)
        self._thread.start()

    async def predict(self, scenes: Sequence[SceneInput], module_mask: Sequence[float]
                      ) -> list[ScenePrediction]:
        """The engine's predictions of ``scenes``, computed with whatever else is waiting.

        Raises:
            RuntimeError: the batcher was closed.
        """
        return await self.submit(scenes, module_mask)

    def submit(self, scenes: Sequence[SceneInput], module_mask: Sequence[float]
               ) -> asyncio.Future:
        """Queue ``scenes`` now and return the future of their predictions, so that the caller
        can do other work while the engine runs (cancelling the future drops the result).

        Raises:
            RuntimeError: the batcher was closed.
        """
        if self._closed:
            raise RuntimeError("the engine batcher is closed")
        loop = asyncio.get_running_loop()
        future = loop.create_future()
        if not scenes:
            future.set_result([])
            return future
        self._queue.put(_Request(list(scenes), tuple(module_mask), future, loop))
        return future

    def close(self) -> None:
        """Finish the requests already queued, then stop the worker."""
        self._closed = True
        self._queue.put(None)
        self._thread.join()

    def _work(self) -> None:
        set_thread_cpus(self.cpus)
        stopping = False
        while not stopping:
            first = self._queue.get()
            if first is None:
                return
            pending, size = [first], len(first.scenes)
            while size < self.max_scenes:
                try:
                    more = self._queue.get_nowait()
                except queue.Empty:
                    break
                if more is None:
                    stopping = True
                    break
                pending.append(more)
                size += len(more.scenes)
            by_mask: dict[tuple[float, ...], list[_Request]] = {}
            for request in pending:
                by_mask.setdefault(request.module_mask, []).append(request)
            for mask, requests in by_mask.items():
                self._run(mask, requests)

    def _run(self, mask: tuple[float, ...], requests: list[_Request]) -> None:
        # Requests cancelled while queued (refused after their scenes were queued, or the client
        # went away) are not run. Read off the loop's thread, the flag may lag: at worst a
        # cancelled request still runs and its result is dropped in _settle.
        requests = [request for request in requests if not request.future.cancelled()]
        if not requests:
            return
        scenes = [scene for request in requests for scene in request.scenes]
        started = time.perf_counter()
        try:
            predictions = self.engine.predict(scenes, mask)
        except Exception as error:  # handed to the awaiting requests, never lost
            if len(requests) > 1:  # find the request at fault; the others still get answers
                for request in requests:
                    self._run(mask, [request])
                return
            _settle(requests[0], error=error)
            return
        if self.on_call is not None:
            self.on_call(time.perf_counter() - started, len(scenes), len(requests))
        start = 0
        for request in requests:
            stop = start + len(request.scenes)
            _settle(request, result=predictions[start:stop])
            start = stop


def _settle(request: _Request, result: Any = None, error: BaseException | None = None) -> None:
    def settle() -> None:
        if request.future.done():  # the client went away and the request was cancelled
            return
        if error is not None:
            request.future.set_exception(error)
        else:
            request.future.set_result(result)

    try:
        request.loop.call_soon_threadsafe(settle)
    except RuntimeError:  # the loop is closed: nobody is waiting any more
        logger.debug("engine result for a closed event loop dropped")
