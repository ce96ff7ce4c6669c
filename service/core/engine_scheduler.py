"""The engine's calls, scheduled so that no request waits behind a large one: two lanes of
worker threads, off the event loop.

- The latency lane (one thread; pinned to ``Settings.engine_cpu`` when set) serves requests of
  at most ``LATENCY_LANE_AGENTS`` agent-rollouts: a planner's snapshot, a small prediction.
  It batches: when it becomes free it takes every small request waiting and runs their scenes
  in one ``Engine.predict`` per module mask (ONNX Runtime's cost here is mostly per graph node,
  not per agent: a 3-agent scene takes 3.6 ms in the fast graph, 100 such scenes in one call
  about 15 ms); a request that finds it idle runs at once.
- The bulk lane (one thread per engine parallel call, at a lower OS priority, on
  ``bulk_cpus``) serves the rest,
  cut into engine calls of at most ``BULK_CALL_AGENTS`` agents (a scene is never split), taken
  round-robin across the large requests waiting, so two batches share the lane and neither
  holds it for its whole length. Running at nice +``workers.BULK_NICE``, its threads take the
  CPU only as the latency lane and the event loop leave it.

A request's future cancelled (its client went away, its gRPC deadline passed, or it was
refused after queueing) stops its remaining calls: its scenes not yet run are dropped and
counted (``dropped_scenes``).
"""

from __future__ import annotations

import asyncio
import collections
import logging
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from service.core.workers import lower_this_threads_priority
from sfmgnet.cpus import set_thread_cpus
from sfmgnet.engine import SceneInput, ScenePrediction

logger = logging.getLogger(__name__)

#: A request of at most this many agent-rollouts (agents summed over its scenes) takes the
#: latency lane: 20 people with 8 candidate plans or 9 modes (180-200) do, a batch of 50
#: scenes of 20 does not. At most this many more ride along in one latency call.
LATENCY_LANE_AGENTS = 256
#: Agents per engine call of the bulk lane: a 1,000-agent batch is two calls, one on each of
#: the lane's threads (a 512-agent scene, about 0.3 s of the default graph on one core, is one).
BULK_CALL_AGENTS = 512

#: (engine seconds, scenes, requests) of every engine call, for the metrics.
EngineCallHook = Callable[[float, int, int], None]


class Predictor(Protocol):
    def predict(self, scenes: Sequence[SceneInput], module_mask: Sequence[float],
                parallel: bool = True) -> list[ScenePrediction]: ...

    @property
    def parallel_calls(self) -> int: ...


@dataclass
class _Request:
    scenes: list[SceneInput]
    module_mask: tuple[float, ...]
    future: asyncio.Future
    loop: asyncio.AbstractEventLoop
    #: Bulk only: the next scene to run, the predictions so far, whether it is settled.
    next_scene: int = 0
    results: list[ScenePrediction | None] = field(default_factory=list)
    running: int = 0
    done: bool = False

    @property
    def agents(self) -> int:
        return sum(scene.n_agents for scene in self.scenes)


class EngineScheduler:
    """Runs the engine calls of concurrent requests on the two lanes (see the module
    docstring).

    Args:
        engine: anything with ``predict(scenes, module_mask, parallel)`` and
            ``parallel_calls`` (the ONNX engine).
        on_call: called after every engine call with (seconds, scenes, requests).
        cpus: the CPUs the latency lane's thread runs on (None: any).
        bulk_cpus: the CPUs the bulk lane's threads run on. None: those of the thread that
            makes the scheduler (a new thread inherits its creator's affinity on Linux): in
            the service the event loop's, every CPU but the latency lane's when pinned.
    """

    def __init__(self, engine: Predictor, on_call: EngineCallHook | None = None,
                 cpus: frozenset[int] | None = None,
                 bulk_cpus: frozenset[int] | None = None,
                 latency_lane_agents: int = LATENCY_LANE_AGENTS,
                 bulk_call_agents: int = BULK_CALL_AGENTS) -> None:
        self.engine, self.on_call, self.cpus = engine, on_call, cpus
        self.bulk_cpus = bulk_cpus
        self.latency_lane_agents, self.bulk_call_agents = latency_lane_agents, bulk_call_agents
        #: Scenes of cancelled requests that were never run.
        self.dropped_scenes = 0
        self._closed = False
        self._latency: queue.SimpleQueue[_Request | None] = queue.SimpleQueue()
        self._bulk: collections.deque[_Request] = collections.deque()
        self._bulk_ready = threading.Condition()
        self._threads = [threading.Thread(target=self._latency_work, name="engine-latency",
                                          daemon=True)]
        self._threads += [threading.Thread(target=self._bulk_work, name=f"engine-bulk-{i}",
                                           daemon=True)
                          for i in range(max(1, engine.parallel_calls))]
        for thread in self._threads:
            thread.start()

    async def predict(self, scenes: Sequence[SceneInput], module_mask: Sequence[float]
                      ) -> list[ScenePrediction]:
        return await self.submit(scenes, module_mask)

    def submit(self, scenes: Sequence[SceneInput], module_mask: Sequence[float]
               ) -> asyncio.Future:
        """Queue ``scenes`` now and return the future of their predictions, so that the caller
        can do other work while the engine runs (cancelling the future drops what is not run
        yet).

        Raises:
            RuntimeError: the scheduler was closed.
        """
        if self._closed:
            raise RuntimeError("the engine scheduler is closed")
        loop = asyncio.get_running_loop()
        future = loop.create_future()
        if not scenes:
            future.set_result([])
            return future
        request = _Request(list(scenes), tuple(module_mask), future, loop)
        if request.agents <= self.latency_lane_agents:
            self._latency.put(request)
        else:
            request.results = [None] * len(request.scenes)
            with self._bulk_ready:
                self._bulk.append(request)
                self._bulk_ready.notify()
        return future

    def close(self) -> None:
        """Finish the requests already queued, then stop the workers."""
        self._closed = True
        self._latency.put(None)
        with self._bulk_ready:
            self._bulk_ready.notify_all()
        for thread in self._threads:
            thread.join()

    # ------------------------------------------------------------------ the latency lane
    def _latency_work(self) -> None:
        set_thread_cpus(self.cpus)
        stopping = False
        while not stopping:
            first = self._latency.get()
            if first is None:
                return
            pending, size = [first], first.agents
            while size < self.latency_lane_agents:
                try:
                    more = self._latency.get_nowait()
                except queue.Empty:
                    break
                if more is None:
                    stopping = True
                    break
                pending.append(more)
                size += more.agents
            by_mask: dict[tuple[float, ...], list[_Request]] = {}
            for request in pending:
                by_mask.setdefault(request.module_mask, []).append(request)
            for mask, requests in by_mask.items():
                self._run_together(mask, requests)

    def _run_together(self, mask: tuple[float, ...], requests: list[_Request]) -> None:
        # Requests cancelled while queued are not run. Read off the loop's thread, the flag
        # may lag: at worst a cancelled request still runs and its result is dropped.
        live = [request for request in requests if not request.future.cancelled()]
        if len(live) < len(requests):
            with self._bulk_ready:  # the counter's lock
                self.dropped_scenes += sum(len(r.scenes) for r in requests if r not in live)
        if not live:
            return
        scenes = [scene for request in live for scene in request.scenes]
        try:
            predictions = self._call(scenes, mask, len(live), parallel=True)
        except Exception as error:  # handed to the awaiting requests, never lost
            if len(live) > 1:  # find the request at fault; the others still get answers
                for request in live:
                    self._run_together(mask, [request])
                return
            _settle(live[0], error=error)
            return
        start = 0
        for request in live:
            stop = start + len(request.scenes)
            _settle(request, result=predictions[start:stop])
            start = stop

    # ------------------------------------------------------------------ the bulk lane
    def _bulk_work(self) -> None:
        set_thread_cpus(self.bulk_cpus)
        lower_this_threads_priority()
        while True:
            taken = self._next_bulk_call()
            if taken is None:
                return
            request, start, stop = taken
            try:
                predictions = self._call(request.scenes[start:stop], request.module_mask, 1,
                                         parallel=False)
            except Exception as error:  # the request fails; its other calls are dropped
                self._finish_bulk(request, start, stop, error=error)
                continue
            self._finish_bulk(request, start, stop, predictions)

    def _next_bulk_call(self) -> tuple[_Request, int, int] | None:
        """The next call of the bulk lane: the scenes of the request at the head, up to
        ``bulk_call_agents`` agents; that request goes to the back. None: closed and empty."""
        with self._bulk_ready:
            while True:
                while self._bulk:
                    request = self._bulk.popleft()
                    if request.future.cancelled() or request.done:
                        self._drop(request)
                        continue
                    start = stop = request.next_scene
                    agents = 0
                    while stop < len(request.scenes) and (
                            stop == start or agents + request.scenes[stop].n_agents
                            <= self.bulk_call_agents):
                        agents += request.scenes[stop].n_agents
                        stop += 1
                    request.next_scene, request.running = stop, request.running + 1
                    if stop < len(request.scenes):
                        self._bulk.append(request)
                    return request, start, stop
                if self._closed:
                    return None
                self._bulk_ready.wait()

    def _drop(self, request: _Request) -> None:
        """Forget a cancelled or failed request (the lock held): its scenes not yet run."""
        if not request.done:
            request.done = True
            self.dropped_scenes += len(request.scenes) - request.next_scene

    def _finish_bulk(self, request: _Request, start: int, stop: int,
                     predictions: list[ScenePrediction] | None = None,
                     error: BaseException | None = None) -> None:
        with self._bulk_ready:
            request.running -= 1
            if error is not None:
                self._drop(request)
                _settle(request, error=error)
                return
            assert predictions is not None  # one of the two, always
            request.results[start:stop] = predictions
            if (not request.done and request.next_scene == len(request.scenes)
                    and request.running == 0):
                request.done = True
                _settle(request, result=list(request.results))

    def _call(self, scenes: list[SceneInput], mask: tuple[float, ...], n_requests: int,
              parallel: bool) -> list[ScenePrediction]:
        started = time.perf_counter()
        predictions = self.engine.predict(scenes, mask, parallel=parallel)
        if self.on_call is not None:
            self.on_call(time.perf_counter() - started, len(scenes), n_requests)
        return predictions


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
