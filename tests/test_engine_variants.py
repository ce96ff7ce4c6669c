"""A planner's variants (candidate plans, modes: several small scenes in one predict) run
compiled one scene a call, each parallel call in an IREE context of its own."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from sfmgnet.engine import Engine, SceneInput
from sfmgnet.model_card import SHIPPED_MODEL


@pytest.fixture(scope="module")
def engine() -> Engine:
    engine = Engine(SHIPPED_MODEL, warm_up=False, parallel_calls=2)
    if not engine.compiled.available:
        pytest.fail(f"the shipped buckets must load here: {engine.compiled.reason}")
    return engine


def variants(window_steps: int, n_agents: int = 21, n_variants: int = 9) -> list[SceneInput]:
    rng = np.random.default_rng(5)
    window = (np.cumsum(rng.normal(0, 0.1, (n_agents, window_steps, 2)), axis=1)
              + rng.uniform(0, 12, (n_agents, 1, 2)))
    out = []
    for c in range(n_variants):
        plan = np.zeros((n_agents, 12, 2))
        mask = np.zeros(n_agents, bool)
        mask[-1] = c > 0
        heading = np.array([np.cos(c), np.sin(c)])
        plan[-1] = window[-1, -1] + 0.4 * np.arange(1, 13)[:, None] * heading
        out.append(SceneInput(window, window[:, -1] + 5.0, plan=plan, plan_mask=mask))
    return out


def test_variants_run_compiled_one_scene_a_call_as_each_alone(engine):
    scenes = variants(engine.window_steps)
    before = dict(engine.path_calls)
    together = engine.predict(scenes)
    assert engine.path_calls["compiled"] - before["compiled"] == len(scenes)
    assert engine.path_calls["onnxruntime"] == before["onnxruntime"]
    for scene, answer in zip(scenes, together, strict=True):
        alone = engine.predict([scene], parallel=False)[0]
        np.testing.assert_array_equal(answer.positions, alone.positions)
        np.testing.assert_array_equal(answer.forces, alone.forces)
    # The plan is followed, and the other variants differ from the plain one.
    np.testing.assert_allclose(together[1].positions[-1], scenes[1].plan[-1], atol=1e-6)
    assert np.abs(together[1].positions - together[0].positions).max() > 1e-6


def test_concurrent_calls_into_one_bucket_never_mix(engine):
    scenes = variants(engine.window_steps, n_variants=4)
    expected = [engine.predict([s], parallel=False)[0].positions for s in scenes]
    with ThreadPoolExecutor(4) as pool:
        found = list(pool.map(lambda k: engine.predict([scenes[k % 4]], parallel=False)[0],
                              range(64)))
    for k, answer in enumerate(found):
        np.testing.assert_array_equal(answer.positions, expected[k % 4])
    bucket = next(b for b in engine.compiled.buckets if b.agents >= 21)
    assert bucket.free.qsize() == len(bucket.functions) == 2  # every context handed back


def test_a_scene_too_large_for_every_bucket_sends_all_to_onnx_runtime(engine):
    scenes = [*variants(engine.window_steps, n_variants=2),
              *variants(engine.window_steps, n_agents=40, n_variants=1)]
    before = dict(engine.path_calls)
    engine.predict(scenes)
    assert engine.path_calls["onnxruntime"] > before["onnxruntime"]
