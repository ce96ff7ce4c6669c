"""Training samples and the staged trainer, on a small synthetic crowd."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from sfmgnet.cli import main
from sfmgnet.config import CrowdConfig, GoalConfig, SFMGParams
from sfmgnet.nn.modules import Recombination, SFMGNet
from sfmgnet.sim.crowd import SyntheticCrowd, generate_crowd
from sfmgnet.train.samples import TARGETS, build_samples
from sfmgnet.train.staged import STAGES, TrainConfig, evaluate_loss, train_staged


@pytest.fixture(scope="module")
def crowd(tmp_path_factory) -> tuple[SyntheticCrowd, object]:
    path = tmp_path_factory.mktemp("crowd") / "crowd.npz"
    generate_crowd(CrowdConfig(n_sims=40, duration_s=12.0, seed=5), SFMGParams()).save(path)
    return SyntheticCrowd.load(path), path


def test_samples_targets_are_the_simulator_forces(crowd):
    crowd, _ = crowd
    samples = build_samples(crowd, "train", GoalConfig(), SFMGParams())
    assert len(samples) > 1000
    # With at most nine others in a run, the nine slot targets add up to the recorded
    # pedestrian force: the per-neighbour targets are the simulator's own pair formula.
    total = samples.neighbour_targets.sum(dim=2)
    torch.testing.assert_close(total, samples.targets[:, :, TARGETS.index("pedestrian")],
                               atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(samples.targets[:, :, :4].sum(dim=2),
                               samples.targets[:, :, TARGETS.index("total")], atol=1e-4,
                               rtol=1e-4)
    f = samples.features
    assert torch.all(f.agent_mask)
    # e_α comes from the IMM, not from the true goals: close to, but not equal to, the truth.
    heading = f.goal_direction[0]
    assert torch.all(torch.isclose(torch.linalg.vector_norm(heading, dim=-1),
                                   torch.tensor(1.0), atol=1e-5))


@pytest.mark.slow
def test_every_stage_learns_and_training_resumes(crowd, tmp_path):
    crowd, _ = crowd
    train = build_samples(crowd, "train", GoalConfig(), SFMGParams(), max_samples=6000)
    dev = build_samples(crowd, "dev", GoalConfig(), SFMGParams(), max_samples=2000)
    torch.manual_seed(0)
    net = SFMGNet()
    before = {stage: evaluate_loss(net, dev, stage) for stage in STAGES}
    checkpoint = tmp_path / "train.ckpt"
    results = train_staged(net, train, dev, TrainConfig(max_epochs=3, batch_size=16),
                           checkpoint)
    # The recombination's starting point is the trained modules with a fresh recombination.
    fresh = copy.deepcopy(net)
    torch.manual_seed(0)
    fresh.recombination = Recombination()
    before["recombination"] = evaluate_loss(fresh, dev, "recombination")
    for result in results:
        if result.stage == "group":
            # Few group samples in so small a crowd: early stopping may keep the initial
            # weights, but never worse ones.
            assert result.dev_mse <= before["group"], result
        elif result.stage == "recombination":
            # Much of the total is already the modules' sum, which a fresh recombination
            # passes on roughly: less room to improve in 3 epochs.
            assert result.dev_mse < 0.95 * before["recombination"], result
        else:
            assert result.dev_mse < 0.95 * before[result.stage], result
    # The recombination must stay alive (at the paper's lr 0.1 every ReLU unit died and its
    # output became a constant).
    with torch.no_grad():
        hidden = torch.relu(net.recombination.hidden(torch.randn(2000, 2)))
    assert (hidden > 0).any(dim=0).sum() >= 4
    # A finished checkpoint resumes to the same network without training again.
    again = SFMGNet()
    resumed = train_staged(again, train, dev, TrainConfig(max_epochs=3, batch_size=16),
                           checkpoint)
    assert [r.dev_mse for r in resumed] == [r.dev_mse for r in results]
    for a, b in zip(net.state_dict().values(), again.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b)


@pytest.mark.slow
def test_train_cli_writes_weights_and_card(crowd, tmp_path, capsys):
    _, path = crowd
    out = tmp_path / "models"
    assert main(["train", "--data", str(path), "--out", str(out), "--checkpoint",
                 str(tmp_path / "ckpt"), "--max-epochs", "1", "--max-train-samples", "3000",
                 "--batch-size", "64", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "| goal |" in printed and "paper's test MSE" in printed
    import json

    card = json.loads((out / "sfmgnet.train.json").read_text())
    assert card["training_data"]["content_sha256"] == SyntheticCrowd.load(path).metadata[
        "content_sha256"]
    assert set(card["stages"]) == set(STAGES)
    assert all(np.isfinite(row["test_mse"]) for row in card["stages"].values())
    assert (out / "sfmgnet.pt").stat().st_size < 200_000


def test_annotation_windows_are_made_as_at_inference(crowd):
    crowd, _ = crowd
    exact = build_samples(crowd, "dev", GoalConfig(), SFMGParams())
    clean = build_samples(crowd, "dev", GoalConfig(), SFMGParams(), annotation_noise_m=0.0)
    noisy = build_samples(crowd, "dev", GoalConfig(), SFMGParams(), annotation_noise_m=0.05)
    # Every phase of the 0.4 s grid is used, so about as many samples as exact windows.
    assert 0.8 * len(exact) < len(clean) <= len(exact)
    assert len(noisy) == len(clean)
    # Interpolating exact 0.4 s samples keeps the speeds; 5 cm of noise inflates them (by
    # about 2%: speed noise of 0.05·√2/0.4 m/s adds in quadrature).
    exact_speed = exact.features.speeds.mean()
    assert abs(clean.features.speeds.mean() - exact_speed) < 0.03 * exact_speed
    assert noisy.features.speeds.mean() > 1.01 * clean.features.speeds.mean()
    # The targets are the simulator's, whatever the window.
    torch.testing.assert_close(noisy.targets, clean.targets)


@pytest.mark.slow
def test_retraining_one_stage_from_given_weights(crowd, tmp_path, capsys):
    _, path = crowd
    first = tmp_path / "first"
    assert main(["train", "--data", str(path), "--out", str(first), "--checkpoint",
                 str(tmp_path / "a.ckpt"), "--max-epochs", "1", "--max-train-samples", "3000",
                 "--batch-size", "64", "--quiet"]) == 0
    again = tmp_path / "again"
    assert main(["train", "--data", str(path), "--out", str(again), "--checkpoint",
                 str(tmp_path / "b.ckpt"), "--max-epochs", "1", "--max-train-samples", "3000",
                 "--batch-size", "64", "--quiet", "--init", str(first / "sfmgnet.pt"),
                 "--stages", "recombination"]) == 0
    import json

    a = torch.load(first / "sfmgnet.pt", weights_only=True)
    b = torch.load(again / "sfmgnet.pt", weights_only=True)
    for name in a:
        same = torch.equal(a[name], b[name])
        assert same != name.startswith("recombination."), name
    card = json.loads((again / "sfmgnet.train.json").read_text())
    assert card["stages"]["goal"]["from"] == str(first / "sfmgnet.pt")
    assert "from" not in card["stages"]["recombination"]
    assert main(["train", "--data", str(path), "--stages", "dreaming"]) == 1
    assert "--stages: unknown dreaming" in capsys.readouterr().err
