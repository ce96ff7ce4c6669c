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
from sfmgnet.engine_contract import WINDOW_STEPS
from sfmgnet.physics.forces import Obstacles
from sfmgnet.physics.geometry import (
    GroupMembership,
    PreparedObstacles,
    group_centroids,
    group_membership,
    nearest_prepared_obstacle,
    neighbour_slots,
    pair_mask,
    prepare_obstacles,
    rotation_into_view,
    slot_padding,
    unit_and_norm,
)
from sfmgnet.tracks import grid_windows

#: Positions in the observation window (the paper's n); defined with the graph's contract.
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
        others_weights: (S, A, A) row α: 1/(|G| − 1) on α's other group members (zeros if
            none), the weights of their centroid.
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
    others_weights: Tensor
    agent_mask: Tensor


class SceneStatics(NamedTuple):
    """What stays fixed while a scene is rolled out, computed once for its 48 steps: the masks,
    the obstacles laid out for nearest-point queries, the neighbour-slot padding and the group
    centroid weights."""

    agent_mask: Tensor
    pairs_valid: Tensor
    slot_padding: Tensor
    obstacles: PreparedObstacles
    groups: GroupMembership


def scene_statics(agent_mask: Tensor, group_id: Tensor, obstacles: Obstacles,
                  dtype: torch.dtype, neighbour_slots: int = NEIGHBOUR_SLOTS) -> SceneStatics:
    """:class:`SceneStatics` of scenes with agents ``agent_mask`` (S, A) bool, groups
    ``group_id`` (S, A) (−1 none) and ``obstacles``."""
    return SceneStatics(
        agent_mask=agent_mask,
        pairs_valid=pair_mask(agent_mask),
        slot_padding=slot_padding(agent_mask, neighbour_slots, dtype),
        obstacles=prepare_obstacles(*obstacles),
        groups=group_membership(agent_mask, group_id, dtype),
    )


def scene_features(window: Tensor, goal: Tensor, statics: SceneStatics,
                   fov_half_angle_rad: float, dt_s: float = SIM_STEP_S,
                   group_geometry: bool = True) -> AgentFeatures:
    """Features of every agent from its position window, in scenes described by ``statics``.

    Args:
        window: (S, A, n, 2) positions at ``dt_s`` steps, the last one "now" [m].
        goal: (S, A, 2) goal points [m]; fov_half_angle_rad: field of view for θ [rad].
        group_geometry: compute θ and the centroid features (net4 of the paper's model);
            False leaves them zero (a network that does not read them: nothing of them is
            then in its exported graph).
    """
    agent_mask = statics.agent_mask
    pos = window[:, :, -1]
    delta_p = window - window[:, :, :1]
    speeds = torch.linalg.vector_norm(window[:, :, 1:] - window[:, :, :-1], dim=-1) / dt_s
    heading, _ = unit_and_norm(goal - pos, _EPS_M)
    desired_velocity = speeds.mean(dim=-1, keepdim=True) * heading

    nearest = nearest_prepared_obstacle(pos, statics.obstacles, _EPS_M)
    neighbours = neighbour_slots(pos, statics.pairs_valid, statics.slot_padding, _EPS_M)
    in_group = statics.groups.in_group
    if group_geometry:  # a Python flag of the network, fixed when the graph is traced
        groups = group_centroids(pos, statics.groups)
        towards_others, _ = unit_and_norm(groups.others_centroid - pos, _EPS_M)
        theta = rotation_into_view(heading, towards_others, fov_half_angle_rad)
        towards_centroid, centroid_distance = unit_and_norm(groups.centroid - pos, _EPS_M)
        centroid_gap = centroid_distance - (groups.size - 1.0) / 2.0
    else:
        theta = centroid_gap = torch.zeros_like(agent_mask, dtype=pos.dtype)
        towards_centroid = torch.zeros_like(pos)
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
        neighbour_valid=neighbours.valid,
        neighbour_index=neighbours.index,
        group_theta=torch.where(in_group, theta, 0.0),
        centroid_direction=torch.where(in_group.unsqueeze(-1), towards_centroid, 0.0),
        centroid_gap=torch.where(in_group, centroid_gap, 0.0),
        in_group=in_group,
        others_weights=statics.groups.others_weights,
        agent_mask=agent_mask,
    )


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
    """Features of every agent from its position window and the scene, in one call
    (:func:`scene_features` of :func:`scene_statics`).

    Args:
        window: (S, A, n, 2) positions at ``dt_s`` steps, the last one "now" [m].
        agent_mask: (S, A) bool; goal: (S, A, 2) goal points [m]; group_id: (S, A) (−1 none).
        obstacles: the scenes' obstacles; fov_half_angle_rad: field of view for θ [rad].
    """
    statics = scene_statics(agent_mask, group_id, obstacles, window.dtype, neighbour_slots)
    return scene_features(window, goal, statics, fov_half_angle_rad, dt_s)


def interpolate_window(history: Tensor, history_mask: Tensor, step_s: float,
                       n_steps: int = WINDOW_STEPS, dt_s: float = SIM_STEP_S) -> Tensor:
    """Resample annotated positions to the network's window: :func:`sfmgnet.tracks.
    resample_windows` on the annotation grid, ending at the last annotated step.

    Args:
        history: (S, A, T, 2) positions at ``step_s`` [m]; history_mask: (S, A, T) bool; the
            last step must be annotated for every real agent, and one more before it. Padded
            agents (fewer than two annotated steps) get zeros.

    Returns:
        (S, A, n_steps, 2) positions at ``dt_s`` steps ending at the last history step [m].
    """
    window = grid_windows(history.detach().double().numpy(),
                          history_mask.numpy().astype(bool), step_s, n_steps, dt_s)
    return torch.from_numpy(window).to(history.dtype)
