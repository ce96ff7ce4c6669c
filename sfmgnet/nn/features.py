"""The network's inputs, computed with the very geometry the simulator's forces use.

Everything here is torch, batched over scenes S and agents A with masks, and ONNX-exportable
(no numpy, no Python branching on tensor values). A missing obstacle, neighbour or group is a
False mask, never a made-up distance.

Observation window: n = 10 positions at 0.1 s, i.e. the last 0.9 s (the paper says n = 10 and
once "1.2 s"; 10 samples at the simulator's 0.1 s step is what we use).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from sfmgnet.contract import SIM_STEP_S
from sfmgnet.physics.forces import Obstacles
from sfmgnet.physics.geometry import (
    group_geometry,
    nearest_neighbours,
    nearest_obstacle_point,
    pair_geometry,
    rotation_into_view,
    unit_and_norm,
)

#: Positions in the observation window (the paper's n).
WINDOW_STEPS = 10
#: Neighbour slots, one net3_i each (the paper's nine).
NEIGHBOUR_SLOTS = 9
#: Length floor when normalising directions [m].
_EPS_M = 1e-6


class AgentFeatures(NamedTuple):
    """Inputs of the four modules for every agent (S, A, ...).

    Attributes:
        delta_p: (S, A, n, 2) window positions minus the first one, Δp(t) [m].
        speeds: (S, A, n − 1) speeds between successive window positions, D(t) [m/s].
        goal_direction: (S, A, 2) e_α, unit vector to the goal point.
        desired_velocity: (S, A, 2) V_desired: mean window speed × e_α [m/s].
        obstacle_distance: (S, A) [m]; obstacle_direction: (S, A, 2) η_αB (from the obstacle
            to the agent); has_obstacle: (S, A) bool.
        neighbour_distance: (S, A, K) [m]; neighbour_direction: (S, A, K, 2) η_αβ (from the
            neighbour to the agent); neighbour_valid: (S, A, K) bool; K = 9 nearest first.
        neighbour_index: (S, A, K) agent index of each neighbour slot.
        group_theta: (S, A) θ, rotation bringing the others' centroid into view [rad].
        centroid_direction: (S, A, 2) n(A, C), unit vector to the group centroid.
        centroid_gap: (S, A) |C − x| − (N − 1)/2 [m]: positive where Eq. 9's attraction acts.
        in_group: (S, A) bool.
        agent_mask: (S, A) bool.
    """

    delta_p: Tensor
    speeds: Tensor
    goal_direction: Tensor
    desired_velocity: Tensor
    obstacle_distance: Tensor
    obstacle_direction: Tensor
    has_obstacle: Tensor
    neighbour_distance: Tensor
    neighbour_direction: Tensor
    neighbour_valid: Tensor
    neighbour_index: Tensor
    group_theta: Tensor
    centroid_direction: Tensor
    centroid_gap: Tensor
    in_group: Tensor
    agent_mask: Tensor


def agent_features(
    window: Tensor,
    agent_mask: Tensor,
    goal: Tensor,
    group_id: Tensor,
    obstacles: Obstacles,
    fov_half_angle_rad: float,
    dt_s: float = SIM_STEP_S,
    neighbour_slots: int = NEIGHBOUR_SLOTS,
) -> AgentFeatures:
    """Features of every agent from its position window and the scene.

    Args:
        window: (S, A, n, 2) positions at ``dt_s`` steps, the last one "now" [m].
        agent_mask: (S, A) bool; goal: (S, A, 2) goal points [m]; group_id: (S, A) (−1 none).
        obstacles: the scenes' obstacles; fov_half_angle_rad: field of view for θ [rad].
    """
    pos = window[:, :, -1]
    delta_p = window - window[:, :, :1]
    speeds = torch.linalg.vector_norm(window[:, :, 1:] - window[:, :, :-1], dim=-1) / dt_s
    heading, _ = unit_and_norm(goal - pos, _EPS_M)
    desired_velocity = speeds.mean(dim=-1, keepdim=True) * heading

    nearest = nearest_obstacle_point(pos, obstacles.segments, obstacles.segment_mask,
                                     obstacles.circles, obstacles.circle_mask, _EPS_M)
    pairs = pair_geometry(pos, agent_mask, _EPS_M)
    neighbours = nearest_neighbours(pairs, neighbour_slots)
    groups = group_geometry(pos, agent_mask, group_id)
    towards_others, _ = unit_and_norm(groups.others_centroid - pos, _EPS_M)
    theta = rotation_into_view(heading, towards_others, fov_half_angle_rad)
    towards_centroid, centroid_distance = unit_and_norm(groups.centroid - pos, _EPS_M)
    in_group = groups.in_group
    zero = torch.zeros_like(theta)
    return AgentFeatures(
        delta_p=delta_p,
        speeds=speeds,
        goal_direction=heading,
        desired_velocity=desired_velocity,
        obstacle_distance=nearest.distance,
        obstacle_direction=nearest.direction,
        has_obstacle=nearest.found & agent_mask,
        neighbour_distance=neighbours.distance,
        neighbour_direction=neighbours.direction,
        neighbour_valid=neighbours.valid & agent_mask.unsqueeze(-1),
        neighbour_index=neighbours.index,
        group_theta=torch.where(in_group, theta, zero),
        centroid_direction=torch.where(in_group.unsqueeze(-1), towards_centroid,
                                       torch.zeros_like(towards_centroid)),
        centroid_gap=torch.where(in_group, centroid_distance - (groups.size - 1.0) / 2.0, zero),
        in_group=in_group,
        agent_mask=agent_mask,
    )


def interpolate_window(history: Tensor, history_mask: Tensor, step_s: float,
                       n_steps: int = WINDOW_STEPS, dt_s: float = SIM_STEP_S) -> Tensor:
    """Resample annotated positions to the network's window by linear interpolation.

    The window ends at the last annotated step; points before the first annotated step of an
    agent are extrapolated back along its first annotated displacement (constant velocity).

    Args:
        history: (S, A, T, 2) positions at ``step_s`` [m]; history_mask: (S, A, T) bool; the
            last step must be annotated for every real agent, and one more before it.

    Returns:
        (S, A, n_steps, 2) positions at ``dt_s`` steps ending at the last history step [m].
    """
    n_hist = history.shape[2]
    dtype = history.dtype
    # Unannotated steps are filled walking back from the end: x_k = 2 x_{k+1} − x_{k+2}
    # (constant velocity). The shape condition is static, so this traces to a fixed graph.
    filled = history.clone()
    for step in range(n_hist - 3, -1, -1):
        known = history_mask[:, :, step].unsqueeze(-1)
        back = 2 * filled[:, :, step + 1] - filled[:, :, step + 2]
        filled[:, :, step] = torch.where(known, history[:, :, step], back)
    # Window sample times, in history steps after the first history step.
    win_t = (torch.arange(n_steps, dtype=dtype) - (n_steps - 1)) * dt_s
    position = win_t / step_s + (n_hist - 1)
    index = position.floor().clamp(0, n_hist - 2).long()
    frac = (position - index.to(dtype)).clamp(0.0, 1.0)
    lower = filled[:, :, index]
    upper = filled[:, :, index + 1]
    return lower + frac[None, None, :, None] * (upper - lower)
