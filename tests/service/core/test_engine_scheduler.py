"""The engine scheduler: concurrent small requests share engine calls and get exactly the
predictions they would get alone; a failing request fails alone; a large request is cut into
calls that a small one never waits behind, two large ones take turns, and a cancelled one's
calls stop."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Sequence

import numpy as np
import pytest

from service.core.engine_scheduler import EngineScheduler
from sfmgnet.engine import Engine, SceneInput, ScenePrediction


class CountingEngine:
    """The real engine, recording its calls (the size of each, and the thread's name) and
    able to refuse one kind of scene; ``gate`` holds every call until set."""

    def __init__(self, engine: Engine) -> None:
        self.engine, self.calls = engine, 0
        self.parallel_calls = 1
        self.gate = threading.Event()
        self.gate.set()
        self.log: list[tuple[str, int]] = []
        self.lock = threading.Lock()

    def predict(self, scenes: Sequence[SceneInput], module_mask: Sequence[float],
                parallel: bool = True) -> list[ScenePrediction]:
        self.gate.wait()
        with self.lock:
            self.calls += 1
            self.log.append((threading.current_thread().name, sum(s.n_agents for s in scenes)))
        if any(scene.n_agents == 13 for scene in scenes):
            raise ValueError("13 agents: refused")
        return self.engine.predict(scenes, module_mask, parallel)


def scenes(n: int, seed: int, window_steps: int) -> list[SceneInput]:
    """``n`` random scenes with windows of the graph's ``window_steps`` positions."""
    rng = np.random.default_rng(seed)
    out = []
    for n_agents in rng.integers(1, 8, n):
        window = np.cumsum(rng.normal(0.1, 0.05, (n_agents, window_steps, 2)), axis=1)
        out.append(SceneInput(window, window[:, -1] + 4.0))
    return out


def test_concurrent_requests_share_engine_calls_and_get_their_own_predictions(engine):
    counting = CountingEngine(engine)
    scheduler = EngineScheduler(counting)
    requests = [scenes(3, seed, engine.window_steps) for seed in range(12)]
    full, no_group = (1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 0.0)
    masks = [full if i % 3 else no_group for i in range(12)]

    async def all_at_once() -> list[list[ScenePrediction]]:
        counting.gate.clear()  # hold the worker on the first call while the rest queue up
        tasks = [asyncio.ensure_future(scheduler.predict(r, m))
                 for r, m in zip(requests, masks, strict=True)]
        await asyncio.sleep(0.2)
        counting.gate.set()
        return await asyncio.gather(*tasks)

    try:
        together = asyncio.run(all_at_once())
    finally:
        scheduler.close()
    # Twelve requests, two module masks: one call per mask for all those queued together (the
    # worker may start on the first request alone before the others are queued).
    assert counting.calls in (2, 3)
    for request, mask, got in zip(requests, masks, together, strict=True):
        alone = engine.predict(request, mask)
        for one, other in zip(alone, got, strict=True):
            np.testing.assert_allclose(other.positions, one.positions, atol=1e-6)
            np.testing.assert_allclose(other.forces, one.forces, atol=1e-6)


def test_a_failing_request_fails_alone(engine):
    counting = CountingEngine(engine)
    scheduler = EngineScheduler(counting)
    good = scenes(2, 0, engine.window_steps)
    window = np.zeros((13, engine.window_steps, 2)) + np.arange(engine.window_steps)[
        None, :, None] * 0.1
    bad = [SceneInput(window, window[:, -1] + 4.0)]

    async def both() -> list:
        counting.gate.clear()
        tasks = [asyncio.ensure_future(scheduler.predict(s, (1.0,) * 4))
                 for s in (good, bad, good)]
        await asyncio.sleep(0.2)
        counting.gate.set()
        return await asyncio.gather(*tasks, return_exceptions=True)

    try:
        first, refused, last = asyncio.run(both())
    finally:
        scheduler.close()
    assert isinstance(refused, ValueError) and "13 agents" in str(refused)
    assert len(first) == len(last) == 2
    np.testing.assert_allclose(first[0].positions, last[0].positions, atol=1e-6)


def test_close_finishes_what_is_queued(engine):
    scheduler = EngineScheduler(engine)

    async def one() -> list[ScenePrediction]:
        return await scheduler.predict(scenes(2, 5, engine.window_steps), (1.0,) * 4)

    assert len(asyncio.run(one())) == 2
    scheduler.close()
    with pytest.raises(RuntimeError, match="closed"):
        asyncio.run(one())


def test_a_request_cancelled_while_queued_is_not_run(engine):
    counting = CountingEngine(engine)
    scheduler = EngineScheduler(counting)
    seen: list[int] = []
    original = counting.predict

    def recording(scenes_, mask, parallel=True):
        seen.append(len(scenes_))
        return original(scenes_, mask, parallel)

    counting.predict = recording  # type: ignore[method-assign]

    async def run() -> list[ScenePrediction]:
        counting.gate.clear()  # the worker waits inside its first call
        first = scheduler.submit(scenes(2, 1, engine.window_steps), (1.0,) * 4)
        await asyncio.sleep(0.2)
        dropped = scheduler.submit(scenes(3, 2, engine.window_steps), (1.0,) * 4)
        kept = scheduler.submit(scenes(4, 3, engine.window_steps), (1.0,) * 4)
        dropped.cancel()
        counting.gate.set()
        await first
        return await kept

    try:
        kept = asyncio.run(run())
    finally:
        scheduler.close()
    assert len(kept) == 4
    assert seen == [2, 4]  # the cancelled request's 3 scenes never reached the engine


def crowd(n_scenes: int, n_agents: int, window_steps: int, seed: int = 0) -> list[SceneInput]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_scenes):
        window = (np.cumsum(rng.normal(0.1, 0.05, (n_agents, window_steps, 2)), axis=1)
                  + rng.uniform(0, 20, (n_agents, 1, 2)))
        out.append(SceneInput(window, window[:, -1] + 4.0))
    return out


def test_a_small_request_does_not_wait_behind_a_large_one(engine):
    counting = CountingEngine(engine)
    scheduler = EngineScheduler(counting, latency_lane_agents=40, bulk_call_agents=60)
    large = crowd(8, 30, engine.window_steps)  # 240 agents: the bulk lane, calls of 60
    small = crowd(1, 5, engine.window_steps, seed=1)
    finished: list[str] = []

    async def run() -> tuple[list, list]:
        async def timed(name: str, request: list[SceneInput]) -> list:
            result = await scheduler.predict(request, (1.0,) * 4)
            finished.append(name)
            return result

        big = asyncio.ensure_future(timed("large", large))
        await asyncio.sleep(0.05)  # the large one is running
        return await asyncio.gather(big, timed("small", small))

    try:
        got_large, got_small = asyncio.run(run())
    finally:
        scheduler.close()
    assert finished == ["small", "large"]
    bulk = [agents for thread, agents in counting.log if thread.startswith("engine-bulk")]
    assert bulk == [60, 60, 60, 60]  # cut into calls of two 30-agent scenes
    assert [thread for thread, _ in counting.log if not thread.startswith("engine-bulk")] == [
        "engine-latency"]
    for got, request in ((got_large, large), (got_small, small)):
        for one, other in zip(engine.predict(request), got, strict=True):
            np.testing.assert_allclose(other.positions, one.positions, atol=1e-6)


def test_two_large_requests_take_turns_and_a_cancelled_one_stops(engine):
    counting = CountingEngine(engine)
    scheduler = EngineScheduler(counting, latency_lane_agents=10, bulk_call_agents=20)
    first, second = crowd(6, 20, engine.window_steps), crowd(12, 20, engine.window_steps, 2)
    order: list[int] = []
    original = counting.predict

    def noting(scenes_, mask, parallel=True):
        order.append(0 if scenes_[0] is first[0] or any(s is scenes_[0] for s in first) else 1)
        return original(scenes_, mask, parallel)

    counting.predict = noting  # type: ignore[method-assign]

    async def run() -> list:
        counting.gate.clear()
        a = scheduler.submit(first, (1.0,) * 4)
        b = scheduler.submit(second, (1.0,) * 4)
        counting.gate.set()
        got = await a
        b.cancel()
        await asyncio.sleep(0.3)
        return got

    try:
        got = asyncio.run(run())
    finally:
        scheduler.close()
    assert len(got) == 6
    assert order[:4] == [0, 1, 0, 1]  # round-robin, one call each
    assert order.count(1) < 12  # the cancelled request's later calls never ran
    assert scheduler.dropped_scenes == 12 - order.count(1)
