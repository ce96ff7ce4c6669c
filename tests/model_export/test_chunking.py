"""How Engine.predict groups scenes into padded calls (sfmgnet.engine.chunk_scenes)."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.engine import MIN_CHUNK_AGENTS, chunk_scenes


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
