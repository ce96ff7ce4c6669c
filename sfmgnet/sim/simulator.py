"""Batched SFMG simulator: many runs stepped together as one (S, A) tensor batch.

No Python loop over agents or runs inside the time loop; the forces come from
:mod:`sfmgnet.physics.forces`, the very code the network's features and rollout use.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import torch

from sfmgnet.config import SFMGParams
from sfmgnet.contract import FORCE_COMPONENTS
from sfmgnet.physics.forces import Obstacles, sfmg_forces
from sfmgnet.physics.integrate import Integrator, SemiImplicitEuler, State

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Scenes:
    """Initial conditions of a batch of runs, padded to A agents (numpy, float64).

    Attributes:
        start: (S, A, 2) [m]; start_velocity: (S, A, 2) [m/s]; goal: (S, A, 2) [m].
        desired_speed: (S, A) [m/s]; agent_mask: (S, A) bool; group_id: (S, A) int (−1 none).
        segments: (S, M, 2, 2) [m]; segment_mask: (S, M); circles: (S, C, 3); circle_mask.
    """

    start: np.ndarray
    start_velocity: np.ndarray
    goal: np.ndarray
    desired_speed: np.ndarray
    agent_mask: np.ndarray
    group_id: np.ndarray
    segments: np.ndarray
    segment_mask: np.ndarray
    circles: np.ndarray
    circle_mask: np.ndarray


@dataclass(frozen=True)
class Recording:
    """What a simulation recorded at every step t = 0..T−1 (state at t·dt and the forces at t).

    Attributes:
        position: (S, T, A, 2) [m]. An agent that has left keeps its last position.
        velocity: (S, T, A, 2) [m/s] (zero once left).
        active: (S, T, A) bool: the agent is in the scene at step t.
        forces: (S, T, A, 5, 2) [m/s²], components in ``contract.FORCE_COMPONENTS`` order.
        total: (S, T, A, 2) [m/s²], the sum of the components (Eq. 10). The velocity update
            applies it and then the speed clamp.
        arrived_step: (S, A) int, the first step at which the agent is no longer active
            because it reached its goal; −1 if it never did.
    """

    position: np.ndarray
    velocity: np.ndarray
    active: np.ndarray
    forces: np.ndarray
    total: np.ndarray
    arrived_step: np.ndarray


def simulate(
    scenes: Scenes,
    params: SFMGParams,
    n_steps: int,
    dt_s: float,
    goal_radius_m: float,
    integrator: Integrator | None = None,
    noise_seed: int = 0,
    progress: Iterable[int] | None = None,
    dtype: torch.dtype = torch.float64,
) -> Recording:
    """Simulate every run of ``scenes`` for ``n_steps`` steps of ``dt_s`` seconds.

    Agents leave the scene (become inactive) on the step after they come within
    ``goal_radius_m`` of their goal.

    Args:
        progress: optional iterable over ``range(n_steps)`` (e.g. a tqdm bar) to report progress.
        noise_seed: seeds the torch generator that draws ξ (used only if params.noise_std > 0).
    """
    integrator = integrator or SemiImplicitEuler()

    def tensor(array: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(array, dtype=dtype)

    goal = tensor(scenes.goal)
    desired_speed = tensor(scenes.desired_speed)
    max_speed = params.max_speed_factor * desired_speed
    group_id = torch.as_tensor(scenes.group_id, dtype=torch.int64)
    obstacles = Obstacles(
        tensor(scenes.segments),
        torch.as_tensor(scenes.segment_mask, dtype=torch.bool),
        tensor(scenes.circles),
        torch.as_tensor(scenes.circle_mask, dtype=torch.bool),
    )
    active = torch.as_tensor(scenes.agent_mask, dtype=torch.bool).clone()
    state = State(tensor(scenes.start), tensor(scenes.start_velocity))
    generator = torch.Generator().manual_seed(noise_seed)

    n_scenes, n_agents = active.shape
    n_components = len(FORCE_COMPONENTS)
    position = np.zeros((n_scenes, n_steps, n_agents, 2), np.float32)
    velocity = np.zeros_like(position)
    total = np.zeros_like(position)
    forces = np.zeros((n_scenes, n_steps, n_agents, n_components, 2), np.float32)
    active_log = np.zeros((n_scenes, n_steps, n_agents), bool)
    arrived_step = torch.full((n_scenes, n_agents), -1, dtype=torch.int64)

    for step in progress if progress is not None else range(n_steps):
        noise = None
        if params.noise_std > 0:
            noise = params.noise_std * torch.randn(
                state.pos.shape, generator=generator, dtype=dtype
            )
        components = sfmg_forces(
            state.pos, state.vel, goal, desired_speed, active, group_id, obstacles, params, noise
        )
        acceleration = components.total
        position[:, step] = state.pos.numpy()
        velocity[:, step] = state.vel.numpy()
        forces[:, step] = components.stacked().numpy()
        total[:, step] = acceleration.numpy()
        active_log[:, step] = active.numpy()

        moved = integrator.step(state, acceleration, max_speed, dt_s)
        keep = active.unsqueeze(-1)
        state = State(
            torch.where(keep, moved.pos, state.pos),
            torch.where(keep, moved.vel, torch.zeros_like(moved.vel)),
        )
        arrived = active & (torch.linalg.vector_norm(goal - state.pos, dim=-1) < goal_radius_m)
        arrived_step = torch.where(arrived, torch.full_like(arrived_step, step + 1), arrived_step)
        active = active & ~arrived

    return Recording(position, velocity, active_log, forces, total, arrived_step.numpy())
