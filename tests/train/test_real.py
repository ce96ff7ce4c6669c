"""Real-data training: samples from the observed steps only, an honest time split, a loss that
goes down, and an export of the result that passes parity."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from model_export.onnx_export import RolloutGraph, export_rollout
from model_export.parity import compare, random_batches
from sfmgnet.config import SFMGParams
from sfmgnet.data import load_scene
from sfmgnet.engine import Engine
from sfmgnet.evaluate.windows import scene_windows
from sfmgnet.nn.calibrated import CalibratedSFMGNet
from sfmgnet.nn.modules import SFMGNet
from sfmgnet.nn.weights import load_network, save_network
from sfmgnet.train.real import RealTrainConfig, predict, time_split, train_calibrated
from sfmgnet.train.real_samples import scene_samples, smoothed_tracks, with_annotation_noise


def eth(data_root):
    return scene_windows(load_scene(data_root, "eth"))


@pytest.mark.slow
def test_changing_any_future_annotation_changes_no_input(data_root):
    windows = eth(data_root).select(np.arange(40))
    rng = np.random.default_rng(0)
    moved = replace(windows, future=windows.future + rng.normal(0, 3.0, windows.future.shape),
                    future_mask=~windows.future_mask)
    for source in ("heading3", "imm"):
        a = scene_samples(windows, source, CalibratedSFMGNet.window_steps)
        b = scene_samples(moved, source, CalibratedSFMGNet.window_steps)
        for name in a.inputs:
            assert torch.equal(a.inputs[name], b.inputs[name]), name
        assert not torch.equal(a.future, b.future)
    # Neither does the rollout see them: every agent moves under the model alone.
    net = CalibratedSFMGNet(SFMGNet()).float()
    a.inputs["module_mask"] = b.inputs["module_mask"] = torch.ones(4)
    with torch.no_grad():
        assert torch.equal(predict(net, a, SFMGParams()), predict(net, b, SFMGParams()))


def test_time_split_shares_no_annotation(data_root):
    windows = eth(data_root)
    train, validation = time_split(windows, 0.2)
    assert train.sum() > 0.7 * windows.n_scenes and validation.sum() > 0.15 * windows.n_scenes
    assert not (train & validation).any()
    stride = 6  # seq_eth: frames per 0.4 s step
    last_train_frame = windows.start_frame[train].max() + 19 * stride
    assert last_train_frame < windows.start_frame[validation].min()


@pytest.mark.slow
def test_a_few_steps_lower_the_loss_and_the_result_exports_with_parity(data_root, tmp_path):
    windows = eth(data_root).select(np.arange(0, 900, 30))  # 30 entries over the recording
    train, _ = time_split(windows, 0.2)
    torch.manual_seed(0)
    # Every training entry in every step, no augmentation or noise: plain gradient descent.
    config = RealTrainConfig(steps=15, entries_per_scene=int(train.sum()), validate_every=5,
                             lr=1e-2, augment=False, noise_augment_m=0.0)
    result = train_calibrated(CalibratedSFMGNet(SFMGNet()), {"eth": windows}, config)
    losses = result.train_losses
    assert len(losses) == 15 and np.isfinite(losses).all()
    assert np.mean(losses[-3:]) < losses[0]
    assert [entry["step"] for entry in result.history] == [0, 5, 10, 15]
    weights = tmp_path / "sfmgnet.pt"
    save_network(result.net, weights)
    out = tmp_path / "sfmgnet.onnx"
    metadata = export_rollout(weights, out)
    assert metadata["architecture"] == "calibrated" and metadata["window_steps"] == "29"
    _write_card(out, metadata)
    engine = Engine(out, warm_up=False)
    assert engine.window_steps == 29
    parity = compare(RolloutGraph(load_network(weights)), engine,
                     random_batches(20, seed=3, scenes_per_batch=5, window_steps=29))
    assert parity["positions_m"] < 1e-6 and parity["forces_mps2"] < 1e-6


def _write_card(out, metadata) -> None:
    import json

    from sfmgnet.engine import card_path_for, file_sha256
    from sfmgnet.engine_contract import contract_description

    card_path_for(out).write_text(json.dumps({
        "onnx_sha256": file_sha256(out), "contract": contract_description(29),
        "architecture": metadata["architecture"]}))


def test_annotation_augmentation_keeps_straight_tracks_and_futures(data_root):
    t = np.arange(8)[:, None] * np.array([0.48, 0.04])  # 1.2 m/s, slightly turned
    straight = np.broadcast_to(t, (2, 3, 8, 2)).copy()
    known = np.ones((2, 3, 8), bool)
    np.testing.assert_allclose(smoothed_tracks(straight, known), straight, atol=1e-12)
    rng = np.random.default_rng(1)
    noisy = straight + rng.normal(0.0, 0.05, straight.shape)
    assert np.abs(smoothed_tracks(noisy, known) - straight).mean() < 0.8 * np.abs(
        noisy - straight).mean()
    gap = known.copy()
    gap[0, 0, 3] = False  # a track with a missing annotation is left as it is
    assert np.array_equal(smoothed_tracks(noisy, gap)[0, 0], noisy[0, 0])
    windows = eth(data_root).select(np.arange(30))
    changed = with_annotation_noise(windows, 0.08, np.random.default_rng(0))
    assert np.array_equal(changed.future, windows.future)
    assert not np.array_equal(changed.history, windows.history)
    assert not changed.history[~windows.history_mask].any()
