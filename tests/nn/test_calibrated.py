"""The calibrated (real-data) model: its kinematic floor, its additive forces, its symmetry."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from model_export.onnx_export import example_inputs
from sfmgnet.nn.calibrated import CalibratedSFMGNet
from sfmgnet.nn.kinematics import (
    TRACK_WINDOW_STEPS,
    NoiseAdaptiveKinematics,
    annotated_track,
    kalman_estimate,
    measured_noise_ratio,
    second_difference_correlation,
    second_difference_sums,
)
from sfmgnet.nn.modules import SFMGNet
from sfmgnet.nn.rollout import network_rollout
from sfmgnet.nn.weights import load_network, save_network
from sfmgnet.physics.forces import Obstacles

DTYPE = torch.float64


def batch(seed: int = 0, n_agents: int = 6) -> dict[str, torch.Tensor]:
    x = example_inputs(3, n_agents, 3, 1, seed=seed, window_steps=TRACK_WINDOW_STEPS)
    return {k: torch.from_numpy(v) for k, v in x.items()}


def run(net: CalibratedSFMGNet, x: dict[str, torch.Tensor], module_mask: torch.Tensor):
    obstacles = Obstacles.of_inputs(x)
    return network_rollout(net, x["window"], x["agent_mask"], x["goal"], x["group_id"],
                           obstacles, module_mask)


def trained_like() -> CalibratedSFMGNet:
    """A calibrated model with every parameter moved off its initial value (seeded)."""
    torch.manual_seed(3)
    net = CalibratedSFMGNet(SFMGNet())
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return net.to(DTYPE).eval()


def test_with_every_force_off_the_rollout_is_constant_velocity_from_the_estimate():
    net, x = trained_like(), batch()
    with torch.no_grad():
        result = run(net, x, torch.zeros(4, dtype=DTYPE))
        estimate = net.kinematics(x["window"])
    real = x["agent_mask"]
    t = 0.4 * torch.arange(1, 13, dtype=DTYPE)[:, None]
    expected = estimate.position[:, :, None] + estimate.velocity[:, :, None] * t
    # The clamp is at least the estimated speed, so it never bites on the floor itself.
    assert torch.allclose(result.positions[real], expected[real], atol=1e-9)
    assert not result.forces[real].any()


def test_the_four_forces_add_up_to_the_total_exactly():
    net, x = trained_like(), batch(seed=1)
    with torch.no_grad():
        forces = run(net, x, torch.ones(4, dtype=DTYPE)).forces
    assert forces[..., :4, :].abs().sum() > 0
    assert torch.equal(forces[..., :4, :].sum(dim=-2), forces[..., 4, :]) or torch.allclose(
        forces[..., :4, :].sum(dim=-2), forces[..., 4, :], atol=1e-12, rtol=0)


def walkers(n_scenes: int, n_agents: int, noise_m: float, seed: int = 0) -> torch.Tensor:
    """(S, A, 8, 2) tracks every 0.4 s: walkers at 0.5–1.5 m/s turning smoothly, plus white
    position noise of std ``noise_m`` [m]."""
    rng = np.random.default_rng(seed)
    t = np.arange(8) * 0.4
    speed = rng.uniform(0.5, 1.5, (n_scenes, n_agents, 1))
    heading = rng.uniform(-math.pi, math.pi, (n_scenes, n_agents, 1)) + 0.1 * t
    arc = np.cumsum(np.concatenate([np.zeros((n_scenes, n_agents, 1)),
                                    np.repeat(speed * 0.4, 7, axis=-1)], axis=-1), axis=-1)
    track = np.stack([arc * np.cos(heading), arc * np.sin(heading)], axis=-1)
    return torch.from_numpy(track + rng.normal(0.0, noise_m, track.shape))


def test_a_smoothly_annotated_scene_gets_the_last_displacement():
    track = walkers(2, 10, noise_m=0.0)
    assert (second_difference_correlation(track) > 0).all()  # smooth turns: positive
    ratio = measured_noise_ratio(second_difference_correlation(track))
    assert torch.equal(ratio, torch.zeros(2, dtype=DTYPE))
    position, step = kalman_estimate(track, ratio)
    assert torch.allclose(position, track[:, :, -1], atol=1e-12)
    assert torch.allclose(step, track[:, :, -1] - track[:, :, -2], atol=1e-12)


def test_a_noisily_annotated_scene_is_smoothed_and_beats_the_last_displacement():
    clean, noisy = walkers(4, 12, noise_m=0.0, seed=1), walkers(4, 12, noise_m=0.08, seed=1)
    correlation = second_difference_correlation(noisy)
    assert (correlation < -0.4).all()  # −2/3 for pure white noise
    estimator = NoiseAdaptiveKinematics().to(DTYPE)
    ratio = estimator.noise_ratio(noisy)
    assert (ratio > 1.0).all()
    _, step = kalman_estimate(noisy, ratio)
    truth = clean[:, :, -1] - clean[:, :, -2]
    last = noisy[:, :, -1] - noisy[:, :, -2]
    assert (step - truth).norm(dim=-1).mean() < 0.7 * (last - truth).norm(dim=-1).mean()


def test_a_standing_person_in_a_noisy_scene_stays_nearly_put():
    track = walkers(1, 8, noise_m=0.08, seed=2)
    track[0, 0] = torch.from_numpy(np.random.default_rng(3).normal(0.0, 0.08, (8, 2)))
    estimate = NoiseAdaptiveKinematics().to(DTYPE)(
        torch.repeat_interleave(track, 4, dim=2)[:, :, 3:])  # 29 positions, every 4th = track
    assert float(estimate.velocity[0, 0].detach().norm()) < 0.15  # m/s; cv's: ~0.3
    assert float(estimate.velocity[0, 1:].detach().norm(dim=-1).min()) > 0.3


def test_padding_and_rotation_leave_the_measured_ratio_unchanged():
    track = walkers(2, 6, noise_m=0.05, seed=4)
    padded = torch.cat([track, torch.zeros(2, 3, 8, 2, dtype=DTYPE)], dim=1)
    angle = 1.1
    rotation = torch.tensor([[math.cos(angle), -math.sin(angle)],
                             [math.sin(angle), math.cos(angle)]], dtype=DTYPE)
    expected = second_difference_correlation(track)
    assert torch.allclose(second_difference_correlation(padded), expected, atol=1e-12)
    assert torch.allclose(second_difference_correlation(track @ rotation.T), expected,
                          atol=1e-12)


def test_the_estimate_reads_every_fourth_window_position():
    x = batch(seed=2)
    track = annotated_track(x["window"])
    assert torch.equal(track[:, :, -1], x["window"][:, :, -1])
    assert torch.equal(track[:, :, 0], x["window"][:, :, -TRACK_WINDOW_STEPS])


@pytest.mark.slow
def test_rollout_rotates_and_mirrors_with_the_scene():
    net, x = trained_like(), batch(seed=4)
    angle = 0.7
    rotation = torch.tensor([[math.cos(angle), -math.sin(angle)],
                             [math.sin(angle), math.cos(angle)]], dtype=DTYPE)
    rotation = rotation @ torch.tensor([[-1.0, 0.0], [0.0, 1.0]], dtype=DTYPE)
    turned = dict(x)
    for name in ("window", "goal", "segments"):
        turned[name] = x[name] @ rotation.T
    turned["circles"] = torch.cat([x["circles"][..., :2] @ rotation.T, x["circles"][..., 2:]],
                                  dim=-1)
    with torch.no_grad():
        plain = run(net, x, torch.ones(4, dtype=DTYPE)).positions
        rotated = run(net, turned, torch.ones(4, dtype=DTYPE)).positions
    real = x["agent_mask"]
    assert torch.allclose((plain @ rotation.T)[real], rotated[real], atol=1e-7)


@pytest.mark.slow
def test_calibrated_weights_round_trip(tmp_path):
    net = trained_like()
    save_network(net, tmp_path / "w.pt")
    loaded = load_network(tmp_path / "w.pt")
    assert isinstance(loaded, CalibratedSFMGNet)
    x = batch(seed=5)
    with torch.no_grad():
        a = run(net.float().double(), x, torch.ones(4, dtype=DTYPE)).positions
        b = run(loaded, x, torch.ones(4, dtype=DTYPE)).positions
    assert torch.allclose(a, b, atol=1e-5)


def test_one_walker_with_the_others_sums_as_history_gets_the_whole_scenes_ratio():
    """What a session relies on: pooling a walker with the second-difference sums of tracks
    seen before is pooling it with those tracks in one scene."""
    track = walkers(2, 7, noise_m=0.06, seed=5)
    estimator = NoiseAdaptiveKinematics().to(DTYPE)
    others = second_difference_sums(track[:, 1:])
    alone = estimator.noise_ratio(track[:, :1])
    pooled = estimator.noise_ratio(track[:, :1], others)
    assert torch.allclose(pooled, estimator.noise_ratio(track), atol=1e-12)
    assert not torch.allclose(pooled, alone)
    assert torch.equal(estimator.noise_ratio(track, torch.zeros(2, 2, dtype=DTYPE)),
                       estimator.noise_ratio(track))


def test_a_zero_history_leaves_the_rollout_exactly_as_without_one():
    net, x = trained_like(), batch(seed=6)
    obstacles = Obstacles.of_inputs(x)
    args = (x["window"], x["agent_mask"], x["goal"], x["group_id"], obstacles,
            torch.ones(4, dtype=DTYPE))
    with torch.no_grad():
        plain = network_rollout(net, *args)
        zero = network_rollout(net, *args, noise_history=torch.zeros(3, 2, dtype=DTYPE))
        other = network_rollout(net, *args, noise_history=torch.tensor([[0.5, -0.2]] * 3,
                                                                       dtype=DTYPE))
        sums, ratio = net.noise_estimate(x["window"], torch.zeros(3, 2, dtype=DTYPE))
    assert torch.equal(plain.positions, zero.positions)
    assert not torch.allclose(plain.positions, other.positions)
    assert torch.equal(sums, second_difference_sums(annotated_track(x["window"])))
    assert torch.equal(ratio, net.kinematics.noise_ratio(annotated_track(x["window"])))
