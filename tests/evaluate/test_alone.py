"""The one-person protocol (sfmgnet.evaluate.alone) on a real scene: causal, alone, and the
session's pooling rule."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sfmgnet.data import load_scene
from sfmgnet.evaluate.alone import (
    alone_errors,
    alone_summary,
    alone_windows,
    causal_noise_history,
    entry_times_s,
)
from sfmgnet.evaluate.registry import network_predictors
from sfmgnet.evaluate.windows import scene_windows
from sfmgnet.noise_history import HISTORY_BINS


@pytest.fixture(scope="module")
def eth(data_root):
    windows = scene_windows(load_scene(data_root, "eth"))
    return windows.select(np.arange(120, 260))


def test_entry_times_follow_the_frames_at_the_annotation_step(eth):
    times = entry_times_s(eth)
    assert (np.diff(times) > 0).all()  # one recording here, in frame order
    # Consecutive frames (the recording's stride) are one annotation step apart; eth's
    # frame numbers also jump by amounts that are not whole strides (its quirk).
    stride = np.diff(eth.start_frame).min()
    consecutive = np.diff(eth.start_frame) == stride
    np.testing.assert_allclose(np.diff(times)[consecutive], eth.step_s, atol=1e-9)


def test_the_history_is_causal_and_spans_at_most_30_s(eth):
    rng = np.random.default_rng(0)
    sums = rng.uniform(0.0, 1.0, (eth.n_scenes, 2))
    pooled = causal_noise_history(eth, sums)
    times = entry_times_s(eth)
    for row in rng.choice(eth.n_scenes, 20, replace=False):
        same = eth.recording == eth.recording[row]
        earlier = same & (times < times[row] - 1e-9) & (
            times >= times[row] - HISTORY_BINS * eth.step_s - 1e-9)
        np.testing.assert_allclose(pooled[row], sums[earlier].sum(axis=0), atol=1e-12)
    first = np.argmin(times)
    assert pooled[first].tolist() == [0.0, 0.0]  # nothing before the first entry


def test_each_target_alone_is_its_own_scene_of_one(eth):
    alone, entry = alone_windows(eth)
    entries, agents = np.nonzero(eth.target_mask)
    assert alone.n_scenes == len(entries) and alone.agent_mask.shape[1] == 1
    assert alone.target_mask.all() and (alone.group_id == -1).all()
    np.testing.assert_array_equal(entry, entries)
    np.testing.assert_array_equal(alone.history[:, 0], eth.history[entries, agents])
    np.testing.assert_array_equal(alone.future[:, 0], eth.future[entries, agents])


def test_the_protocols_variants_score_the_same_targets(eth):
    predictor = network_predictors(Path("models/sfmgnet.pt"))["sfmgnet"]
    plain = predictor.predict(eth)
    e = alone_errors(predictor, eth, plain.positions, plain.noise_sums)
    summary = alone_summary(e, eth.n_scenes)
    assert summary["targets"] == int(eth.target_mask.sum())
    assert {len(v) for v in e.ade.values()} == {summary["targets"]}
    # The history moves the answer (it is read), alone differs from the crowd.
    assert not np.allclose(e.ade["alone_history"], e.ade["alone_own"])
    assert not np.allclose(e.ade["crowd_history"], e.ade["crowd"])
    assert summary["ade_ratio"]["low"] <= summary["ade_ratio"]["ratio"] <= (
        summary["ade_ratio"]["high"])
