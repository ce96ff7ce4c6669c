"""Canonical scenes for the interpretability check: each of SFMGNet's forces beside the
analytic SFMG force on the same state (lone walker, walkers along and towards a wall, head-on
pair, group with a member behind)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from sfmgnet.config import SFMGParams
from sfmgnet.contract import ABLATIONS, SIM_STEP_S
from sfmgnet.nn.features import agent_features
from sfmgnet.nn.rollout import RolloutNetwork
from sfmgnet.physics.forces import Obstacles, sfmg_forces

DTYPE = torch.float64


@dataclass(frozen=True)
class CanonicalScene:
    """Agents walking straight at constant velocity through the window, towards goals."""

    title: str
    start: list[list[float]]
    velocity: list[list[float]]
    goal: list[list[float]]
    group_id: list[int]
    walls: list[list[list[float]]]

    def window(self, n_steps: int) -> torch.Tensor:
        """(1, A, n, 2) positions at 0.1 s, the last at ``start``."""
        t = (torch.arange(n_steps, dtype=DTYPE) - (n_steps - 1)) * SIM_STEP_S
        start = torch.tensor(self.start, dtype=DTYPE)[:, None, :]
        return (start + t[None, :, None] * torch.tensor(self.velocity, dtype=DTYPE)[:, None])[None]

    def obstacles(self) -> Obstacles:
        empty = Obstacles.empty(1, DTYPE)
        if not self.walls:
            return empty
        segments = torch.tensor([self.walls], dtype=DTYPE)
        return empty._replace(segments=segments,
                              segment_mask=torch.ones(1, len(self.walls), dtype=torch.bool))


CANONICAL_SCENES = (
    CanonicalScene("lone walker", [[0.0, 0.0]], [[1.2, 0.0]], [[10.0, 0.0]], [-1], []),
    CanonicalScene("walker 0.5 m below a wall", [[0.0, 0.0]], [[1.2, 0.0]], [[10.0, 0.0]],
                   [-1], [[[-10.0, 0.5], [10.0, 0.5]]]),
    CanonicalScene("walker heading at 45° for a wall 0.5 m away", [[0.0, 0.0]],
                   [[0.85, 0.85]], [[7.0, 7.0]], [-1], [[[-10.0, 0.5], [10.0, 0.5]]]),
    CanonicalScene("head-on pair 1 m apart", [[-0.5, 0.05], [0.5, -0.05]],
                   [[1.2, 0.0], [-1.2, 0.0]], [[10.0, 0.0], [-10.0, 0.0]], [-1, -1], []),
    CanonicalScene("group of two, leader 0.8 m ahead", [[0.8, 0.0], [0.0, 0.0]],
                   [[1.2, 0.0], [1.2, 0.0]], [[10.8, 0.0], [10.0, 0.0]], [0, 0], []),
)


def canonical_forces(net: RolloutNetwork, scene: CanonicalScene,
                     params: SFMGParams | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """(network, analytic): each (A, 5, 2) goal, obstacle, pedestrian, group, total [m/s²],
    the network's at the first step of its rollout. The analytic forces use the window's speed
    as v⁰ and the scene's goals."""
    params = params or SFMGParams()
    net = net.to(DTYPE)
    window = scene.window(net.window_steps)
    n_agents = window.shape[1]
    mask = torch.ones(1, n_agents, dtype=torch.bool)
    goal = torch.tensor([scene.goal], dtype=DTYPE)
    group = torch.tensor([scene.group_id])
    features = agent_features(window, mask, goal, group, scene.obstacles(),
                              params.fov_half_angle_rad)
    with torch.no_grad():
        start = net.start(window, SIM_STEP_S, params)
        network = net.rollout_forces(features, torch.tensor(ABLATIONS["full"], dtype=DTYPE),
                                     start.state, start.context)[0]
    velocity = torch.tensor([scene.velocity], dtype=DTYPE)
    speed = torch.linalg.vector_norm(velocity, dim=-1)
    f = sfmg_forces(window[:, :, -1], velocity, goal, speed, mask, group, scene.obstacles(),
                    params)
    analytic = torch.stack([f.goal, f.obstacle, f.pedestrian, f.group, f.total], dim=2)[0]
    return network, analytic


def cosine(a: torch.Tensor, b: torch.Tensor) -> float:
    """Cosine between two 2-vectors (0 if either is zero)."""
    norms = float(torch.linalg.vector_norm(a) * torch.linalg.vector_norm(b))
    return float((a * b).sum()) / norms if norms > 0 else 0.0
