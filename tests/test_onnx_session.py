"""The optimised-graph cache: the cached graph gives the very numbers of a fresh
optimisation, a damaged cache file is rebuilt, an unwritable cache falls back to memory."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.engine import Engine, SceneInput
from sfmgnet.model_card import SHIPPED_MODEL
from sfmgnet.onnx_session import CACHE_DIR_ENV, optimized_graph_path


def scenes(window_steps: int) -> list[SceneInput]:
    rng = np.random.default_rng(3)
    out = []
    for n_agents in (1, 7, 40):
        window = np.cumsum(rng.normal(0, 0.1, (n_agents, window_steps, 2)),
                           axis=1)
        out.append(SceneInput(window, window[:, -1] + 5.0))
    return out


def positions(engine: Engine) -> list[np.ndarray]:
    return [p.positions for p in engine.predict(scenes(engine.window_steps))]


@pytest.mark.slow
def test_cached_graph_gives_the_same_numbers_bit_for_bit(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_DIR_ENV, str(tmp_path / "cache"))
    first = Engine(SHIPPED_MODEL, warm_up=False, compiled=False)
    cached = optimized_graph_path(first.sha256)
    assert cached.is_file()  # written by the first start
    second = Engine(SHIPPED_MODEL, warm_up=False, compiled=False)  # loads it
    for a, b in zip(positions(first), positions(second), strict=True):
        np.testing.assert_array_equal(a, b)
    cached.write_bytes(b"not a graph")
    third = Engine(SHIPPED_MODEL, warm_up=False, compiled=False)
    for a, b in zip(positions(first), positions(third), strict=True):
        np.testing.assert_array_equal(a, b)
    assert cached.stat().st_size > 1000  # rebuilt
    assert not list(cached.parent.glob("*.partial"))


def test_an_unwritable_cache_optimises_in_memory(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("a file where the cache folder should be")
    monkeypatch.setenv(CACHE_DIR_ENV, str(blocked / "cache"))
    engine = Engine(SHIPPED_MODEL, warm_up=False, compiled=False)
    assert all(np.isfinite(p).all() for p in positions(engine))
