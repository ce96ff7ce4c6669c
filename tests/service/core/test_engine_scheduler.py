"""The engine batcher: concurrent requests share engine calls and get exactly the predictions
they would get alone; a failing request fails alone."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Sequence

import numpy as np
import pytest

from service.core.engine_scheduler import EngineBatcher
from sfmgnet.engine import Engine, SceneInput, ScenePrediction


class CountingEngine:
    """The real engine, counting its calls and able to refuse one kind of scene."""

    def __init__(self, engine: Engine) -> None:
        self.engine, self.calls = engine, 0
        self.gate = threading.Event()
        self.gate.set()

    def predict(self, scenes: Sequence[SceneInput], module_mask: Sequence[float]
                ) -> list[ScenePrediction]:
        self.gate.wait()
        self.calls += 1
        if any(scene.n_agents == 13 for scene in scenes):
            raise ValueError("13 agents: refused")
        return self.engine.predict(scenes, module_mask)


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
    batcher = EngineBatcher(counting)
    requests = [scenes(3, seed, engine.window_steps) for seed in range(12)]
    full, no_group = (1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 0.0)
    masks = [full if i % 3 else no_group for i in range(12)]

    async def all_at_once() -> list[list[ScenePrediction]]:
        counting.gate.clear()  # hold the worker on the first call while the rest queue up
        tasks = [asyncio.ensure_future(batcher.predict(r, m))
                 for r, m in zip(requests, masks, strict=True)]
        await asyncio.sleep(0.2)
        counting.gate.set()
        return await asyncio.gather(*tasks)

    try:
        together = asyncio.run(all_at_once())
    finally:
        batcher.close()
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
    batcher = EngineBatcher(counting)
    good = scenes(2, 0, engine.window_steps)
    window = np.zeros((13, engine.window_steps, 2)) + np.arange(engine.window_steps)[
        None, :, None] * 0.1
    bad = [SceneInput(window, window[:, -1] + 4.0)]

    async def both() -> list:
        counting.gate.clear()
        tasks = [asyncio.ensure_future(batcher.predict(s, (1.0,) * 4))
                 for s in (good, bad, good)]
        await asyncio.sleep(0.2)
        counting.gate.set()
        return await asyncio.gather(*tasks, return_exceptions=True)

    try:
        first, refused, last = asyncio.run(both())
    finally:
        batcher.close()
    assert isinstance(refused, ValueError) and "13 agents" in str(refused)
    assert len(first) == len(last) == 2
    np.testing.assert_allclose(first[0].positions, last[0].positions, atol=1e-6)


def test_close_finishes_what_is_queued(engine):
    batcher = EngineBatcher(engine)

    async def one() -> list[ScenePrediction]:
        return await batcher.predict(scenes(2, 5, engine.window_steps), (1.0,) * 4)

    assert len(asyncio.run(one())) == 2
    batcher.close()
    with pytest.raises(RuntimeError, match="closed"):
        asyncio.run(one())


def test_a_request_cancelled_while_queued_is_not_run(engine):
    counting = CountingEngine(engine)
    batcher = EngineBatcher(counting)
    seen: list[int] = []
    original = counting.predict

    def recording(scenes_, mask):
        seen.append(len(scenes_))
        return original(scenes_, mask)

    counting.predict = recording  # type: ignore[method-assign]

    async def run() -> list[ScenePrediction]:
        counting.gate.clear()  # the worker waits inside its first call
        first = batcher.submit(scenes(2, 1, engine.window_steps), (1.0,) * 4)
        await asyncio.sleep(0.2)
        dropped = batcher.submit(scenes(3, 2, engine.window_steps), (1.0,) * 4)
        kept = batcher.submit(scenes(4, 3, engine.window_steps), (1.0,) * 4)
        dropped.cancel()
        counting.gate.set()
        await first
        return await kept

    try:
        kept = asyncio.run(run())
    finally:
        batcher.close()
    assert len(kept) == 4
    assert seen == [2, 4]  # the cancelled request's 3 scenes never reached the engine
