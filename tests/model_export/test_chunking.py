"""How Engine.predict groups scenes into padded calls (sfmgnet.engine_batching.chunk_scenes)."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.engine_batching import MIN_CHUNK_AGENTS, chunk_scenes
from sfmgnet.engine_contract import OUTPUTS


def test_equal_scenes_split_evenly_between_the_threads():
    # Filling calls up to half the agents gave 12 + 12 + 1: the last scene paid a call alone.
    assert [len(c) for c in chunk_scenes([20] * 25, 2, 2048)] == [13, 12]
    assert [len(c) for c in chunk_scenes([20] * 50, 2, 2048)] == [25, 25]
    # Beyond one call per thread: full rounds of equal calls.
    assert [len(c) for c in chunk_scenes([20] * 1000, 2, 2048)] == [100] * 10


def test_small_batches_stay_whole_and_large_scenes_alone():
    assert chunk_scenes([5, 1, 30, 7], 2, 2048) == [[1, 0, 3, 2]]  # under 2 × 64 agents
    assert sum(1 for _ in chunk_scenes([MIN_CHUNK_AGENTS] * 2, 2, 2048)) == 2
    assert chunk_scenes([3000, 5], 2, 2048) == [[1], [0]]  # larger than a call: alone


@pytest.mark.parametrize("seed", range(5))
def test_every_scene_once_within_the_padding_limit(seed):
    rng = np.random.default_rng(seed)
    n_agents = rng.integers(1, 60, rng.integers(1, 200)).tolist()
    chunks = chunk_scenes(n_agents, 2, 128)
    assert sorted(i for chunk in chunks for i in chunk) == list(range(len(n_agents)))
    for chunk in chunks:
        padded = len(chunk) * max(n_agents[i] for i in chunk)
        assert padded <= 128 or len(chunk) == 1
    if sum(n_agents) >= 2 * MIN_CHUNK_AGENTS:
        assert len(chunks) >= 2  # both threads get work


def test_many_padded_scenes_trimmed_to_their_agents_give_the_one_call_answer():
    """run_many_padded (the sfmgnet-onnx predictor's path) moves each scene's real agents to
    the front and trims the padding; the answer must be the untrimmed call's, with padding
    rows zero, wherever the padding sits among the agents."""
    from pathlib import Path

    from sfmgnet.engine import Engine, SceneInput, _padded

    engine = Engine(Path("models/sfmgnet-fast.onnx"), warm_up=False, compiled=False,
                    max_batch_agents=64, parallel_calls=2)
    rng = np.random.default_rng(3)
    scenes = []
    for n_agents in rng.integers(1, 12, 40):
        window = np.cumsum(rng.normal(0, 0.1, (n_agents, engine.window_steps, 2)), axis=1)
        window += rng.uniform(-6, 6, (n_agents, 1, 2))
        scenes.append(SceneInput(window, window[:, -1] + rng.normal(0, 5, (n_agents, 2)),
                                 rng.integers(-1, 2, n_agents),
                                 rng.normal(0, 4, (2, 2, 2)), None))
    batch = _padded(scenes, (1.0, 1.0, 1.0, 1.0))
    # Scatter the padding: every scene's slots in a random order of their own.
    order = np.argsort(rng.random(batch["agent_mask"].shape), axis=1)
    rows = np.arange(len(scenes))[:, None]
    for name in ("window", "agent_mask", "goal", "group_id"):
        batch[name] = batch[name][rows, order]
    whole = engine.session.run(None, batch)
    trimmed = engine.run_many_padded(batch)
    assert engine.path_calls["onnxruntime"] >= 4  # it was split: 40 scenes, 64 agents a call
    real = batch["agent_mask"]
    for (shape, _, _), one, many in zip(OUTPUTS.values(), whole, trimmed, strict=True):
        if not shape.startswith("S, A"):  # one value a scene (the noise statistic)
            np.testing.assert_allclose(many, one, rtol=1e-12, atol=1e-15)
            continue
        assert np.abs(one[real] - many[real]).max() < 1e-9
        assert not many[~real].any()
