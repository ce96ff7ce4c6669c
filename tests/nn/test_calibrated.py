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
    TrackKinematics,
    annotated_track,
    track_statistics,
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
    obstacles = Obstacles(x["segments"], x["segment_mask"], x["circles"], x["circle_mask"])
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


def test_initial_estimate_is_cv3():
    x = batch(seed=2)
    estimate = TrackKinematics().to(DTYPE)(x["window"])
    track = annotated_track(x["window"])
    cv3 = (track[:, :, -1] - track[:, :, -4]) / 3 / 0.4
    # The first four displacements keep softmax weight e⁻⁶ each: 0.8% of the three.
    assert torch.allclose(estimate.velocity, cv3, atol=0.02)
    assert torch.equal(estimate.position, track[:, :, -1])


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


def test_track_statistics_tell_noise_from_a_smooth_walk():
    t = torch.arange(8, dtype=DTYPE)[:, None] * 0.4
    smooth = (t * torch.tensor([1.2, 0.0], dtype=DTYPE))[None, None]
    rng = np.random.default_rng(0)
    noisy = smooth + torch.from_numpy(rng.normal(0, 0.08, (1, 1, 8, 2)))
    calm, rough = track_statistics(smooth)[0, 0], track_statistics(noisy)[0, 0]
    assert calm[0] == pytest.approx(1.2)  # mean speed [m/s]
    assert calm[1] == pytest.approx(0.0, abs=1e-12) and rough[1] > 0.2  # roughness
    assert calm[2] == pytest.approx(1.0, abs=0.01)  # straight (up to the 2 cm floor)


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
