"""SFMGNet's features, modules and rollout: shapes, masks, ablations, and that the features
are the physics' own geometry."""

from __future__ import annotations

import copy
import math

import pytest
import torch

from sfmgnet.config import SFMGParams
from sfmgnet.contract import ABLATIONS
from sfmgnet.nn.features import agent_features, interpolate_window
from sfmgnet.nn.modules import MODULES, SFMGNet
from sfmgnet.nn.rollout import network_rollout
from sfmgnet.physics.forces import Obstacles, sfmg_forces

DTYPE = torch.float64
P = SFMGParams()


def straight_windows(n_scenes: int, n_agents: int, seed: int = 0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    start = torch.rand(n_scenes, n_agents, 1, 2, generator=generator, dtype=DTYPE) * 8
    velocity = (torch.rand(n_scenes, n_agents, 1, 2, generator=generator, dtype=DTYPE) - 0.5) * 2
    steps = torch.arange(10, dtype=DTYPE)[None, None, :, None] * 0.1
    return start + steps * velocity


def wall_obstacles(n_scenes: int) -> Obstacles:
    return Obstacles(
        torch.tensor([[[[-10.0, -1.0], [20.0, -1.0]]]], dtype=DTYPE).expand(n_scenes, 1, 2, 2),
        torch.ones(n_scenes, 1, dtype=torch.bool),
        torch.tensor([[[4.0, 4.0, 0.5]]], dtype=DTYPE).expand(n_scenes, 1, 3),
        torch.ones(n_scenes, 1, dtype=torch.bool),
    )


@pytest.fixture
def net() -> SFMGNet:
    torch.manual_seed(0)
    return SFMGNet().to(DTYPE)


def test_features_are_the_physics_geometry():
    """The obstacle, neighbour and group inputs reproduce the simulator's forces exactly when
    plugged into the analytic formulas: one geometry, not two."""
    window = straight_windows(2, 5)
    mask = torch.tensor([[True] * 5, [True, True, True, False, False]])
    goal = window[:, :, -1] + torch.tensor([3.0, 1.0], dtype=DTYPE)
    group = torch.tensor([[0, 0, -1, 1, 1], [0, 0, 0, -1, -1]])
    f = agent_features(window, mask, goal, group, wall_obstacles(2), P.fov_half_angle_rad)
    physics = sfmg_forces(window[:, :, -1], torch.zeros_like(goal), goal,
                          torch.ones(2, 5, dtype=DTYPE), mask, group, wall_obstacles(2), P)
    # Eq. 3 from the features
    obstacle = P.U0 * torch.exp(-f.obstacle_distance / P.R)[..., None] * f.obstacle_direction
    obstacle = torch.where(f.has_obstacle[..., None], obstacle, torch.zeros_like(obstacle))
    torch.testing.assert_close(obstacle, physics.obstacle)
    # Eqs. 4-6 summed over the neighbour slots
    cos_phi = -(f.neighbour_direction * f.goal_direction[:, :, None]).sum(-1)
    weight = P.lambda_ + (1 - P.lambda_) * (1 + cos_phi) / 2
    pair = (P.V0 * torch.exp(-f.neighbour_distance / P.sigma) * weight)[..., None] * \
        f.neighbour_direction
    pair = torch.where(f.neighbour_valid[..., None], pair, torch.zeros_like(pair)).sum(2)
    torch.testing.assert_close(pair, physics.pedestrian)
    # Eq. 9's threshold from the gap feature
    assert torch.equal(f.in_group[1], torch.tensor([True, True, True, False, False]))
    assert not f.neighbour_valid[1, :, 2:].any()  # two other real agents at most
    assert not f.neighbour_valid[1, 3:].any()  # padding has no neighbours


def test_forward_shapes_masks_and_ablations(net):
    window = straight_windows(3, 4)
    mask = torch.tensor([[True] * 4, [True, False, False, False], [True, True, False, False]])
    goal = window[:, :, -1] + 5.0
    group = torch.tensor([[0, 0, -1, -1], [-1, -1, -1, -1], [-1, -1, -1, -1]])
    f = agent_features(window, mask, goal, group, Obstacles.empty(3, DTYPE),
                       P.fov_half_angle_rad)
    out = net(f, torch.tensor(ABLATIONS["full"], dtype=DTYPE))
    assert out.shape == (3, 4, 5, 2)
    assert torch.all(out[~mask] == 0)  # padding
    assert torch.all(out[:, :, MODULES.index("obstacle")] == 0)  # no obstacles at all
    assert torch.all(out[1, 0, MODULES.index("pedestrian")] == 0)  # a lone agent
    assert torch.all(out[1:, :, MODULES.index("group")] == 0)  # nobody in a group
    assert torch.any(out[0, :2, MODULES.index("group")] != 0)
    att = net(f, torch.tensor(ABLATIONS["att"], dtype=DTYPE))
    assert torch.all(att[:, :, 1:4] == 0)
    torch.testing.assert_close(att[:, :, 0], out[:, :, 0])


def test_nine_neighbour_slots_are_independent_instances(net):
    window = straight_windows(1, 12)
    f = agent_features(window, torch.ones(1, 12, dtype=torch.bool), window[:, :, -1] + 3.0,
                       torch.full((1, 12), -1), Obstacles.empty(1, DTYPE), P.fov_half_angle_rad)
    per_slot = net.pedestrian.per_neighbour(f)
    assert per_slot.shape == (1, 12, 9, 2)
    # Same inputs in two slots give different outputs: the slots do not share weights.
    same = f._replace(neighbour_distance=torch.ones_like(f.neighbour_distance),
                      neighbour_direction=torch.tensor([1.0, 0.0], dtype=DTYPE).expand_as(
                          f.neighbour_direction))
    slots = net.pedestrian.per_neighbour(same)[0, 0]
    assert not torch.allclose(slots[0], slots[1])


def test_interpolated_window_of_straight_motion_is_exact():
    t = torch.arange(8, dtype=DTYPE) * 0.4
    history = torch.stack([1.0 + 1.2 * t, 2.0 - 0.5 * t], -1)[None, None]
    mask = torch.ones(1, 1, 8, dtype=torch.bool)
    window = interpolate_window(history, mask, step_s=0.4)
    expected_t = t[-1] + (torch.arange(10, dtype=DTYPE) - 9) * 0.1
    torch.testing.assert_close(window[0, 0], torch.stack([1.0 + 1.2 * expected_t,
                                                          2.0 - 0.5 * expected_t], -1))
    # An agent seen at the last two steps only is extrapolated back at constant velocity.
    short_mask = mask.clone()
    short_mask[..., :6] = False
    torch.testing.assert_close(interpolate_window(history * short_mask[..., None], short_mask,
                                                  0.4), window)


@pytest.mark.slow
def test_rollout_shapes_and_padding(net):
    window = straight_windows(2, 3)
    mask = torch.tensor([[True, True, True], [True, False, False]])
    result = network_rollout(net, window, mask, window[:, :, -1] + 4.0,
                             torch.full((2, 3), -1), wall_obstacles(2),
                             torch.tensor(ABLATIONS["full"], dtype=DTYPE))
    assert result.positions.shape == (2, 3, 12, 2)
    assert result.forces.shape == (2, 3, 12, 5, 2)
    # Padding stays where it was and feels nothing.
    assert torch.all(result.positions[1, 1:] == window[1, 1:, -1:].expand(-1, 12, -1))
    assert torch.all(result.forces[1, 1:] == 0)
    # Speeds respect the clamp: 1.3 × the window's mean speed.
    speed = torch.linalg.vector_norm(result.velocities[0], dim=-1)
    mean = torch.linalg.vector_norm(window[0, :, 1:] - window[0, :, :-1], dim=-1).mean(-1) / 0.1
    assert torch.all(speed <= 1.3 * mean[:, None] + 1e-9)
    assert math.isfinite(result.positions.abs().max().item())


@pytest.mark.slow
def test_the_network_evaluated_every_fourth_step_holds_its_accelerations(net):
    window = straight_windows(2, 3)
    mask = torch.ones(2, 3, dtype=torch.bool)
    args = (window, mask, window[:, :, -1] + 4.0, torch.full((2, 3), -1), wall_obstacles(2),
            torch.tensor(ABLATIONS["full"], dtype=DTYPE))
    calls = []

    def counting(features, module_mask):
        calls.append(features.delta_p.clone())
        return SFMGNet.forward(net, features, module_mask)

    held = copy.deepcopy(net)
    held.forward = counting  # type: ignore[method-assign]
    fast = network_rollout(held, *args, evaluate_every=4)
    assert len(calls) == 12  # once per 0.4 s output step, not 48 times
    # The window still slides every 0.1 s: successive evaluations see windows 4 steps apart.
    assert not torch.allclose(calls[1], calls[0])
    every_step = network_rollout(net, *args)
    # The first output step starts from the same state, so its forces are the same; later the
    # held accelerations make the two rollouts differ.
    torch.testing.assert_close(fast.forces[:, :, 0], every_step.forces[:, :, 0])
    assert not torch.allclose(fast.positions[:, :, -1], every_step.positions[:, :, -1])
    with pytest.raises(ValueError, match="evaluate_every"):
        network_rollout(net, *args, evaluate_every=3)
