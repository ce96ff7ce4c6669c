"""The forces of the social force model with groups (SFMG), paper section 3, Eqs. 1–10.

Every force is an acceleration per unit mass [m/s²], batched as (S, A, 2) with an agent mask;
padded or absent agents get exactly zero. Each formula is written once, here; the simulator, the
network's training targets and the exported rollout call these functions.

References:
    Helbing & Molnár (1995), Social force model for pedestrian dynamics, Phys. Rev. E 51.
    Moussaïd et al. (2010), The walking behaviour of pedestrian social groups and its impact
    on crowd dynamics, PLoS ONE 5(4).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import torch
from torch import Tensor

from sfmgnet.config import SFMGParams
from sfmgnet.contract import GOAL_DISTANCE_M
from sfmgnet.physics.geometry import (
    GroupGeometry,
    NearestObstacle,
    PairGeometry,
    group_geometry,
    nearest_neighbours,
    nearest_obstacle_point,
    pair_geometry,
    rotation_into_view,
    unit_and_norm,
)


def _masked(force: Tensor, mask: Tensor) -> Tensor:
    """Zero the force of every agent where ``mask`` (S, A) is False."""
    return torch.where(mask.unsqueeze(-1), force, torch.zeros_like(force))


def desired_direction(pos: Tensor, goal: Tensor, eps: float) -> Tensor:
    """Desired direction e_α = (x⁰_α − x_α) / |x⁰_α − x_α| (text after Eq. 2).

    Args:
        pos: (S, A, 2) positions [m]; goal: (S, A, 2) goal points [m].

    Returns:
        (S, A, 2) unit vectors (zero where the agent stands on its goal).
    """
    direction, _ = unit_and_norm(goal - pos, eps)
    return direction


def goal_acceleration(
    vel: Tensor, direction: Tensor, desired_speed: Tensor, agent_mask: Tensor, tau: float
) -> Tensor:
    """Acceleration towards the goal, Eq. 2: f⁰_α = (v⁰_α e_α − v_α) / τ.

    Args:
        vel: (S, A, 2) velocity [m/s]; direction: (S, A, 2) unit e_α.
        desired_speed: (S, A) v⁰_α [m/s]; agent_mask: (S, A) bool; tau: τ [s].

    Returns:
        (S, A, 2) [m/s²].
    """
    # f⁰ = (v⁰ e − v) / τ
    force = (desired_speed.unsqueeze(-1) * direction - vel) / tau
    return _masked(force, agent_mask)


def obstacle_repulsion(
    nearest: NearestObstacle, agent_mask: Tensor, U0: float, R: float
) -> Tensor:
    """Repulsion from the nearest obstacle point, Eq. 3: f_αB = U⁰ exp(−d_αB / R) η_αB.

    Args:
        nearest: output of :func:`~sfmgnet.physics.geometry.nearest_obstacle_point`.
        agent_mask: (S, A) bool; U0 [m/s²]; R [m].

    Returns:
        (S, A, 2) [m/s²], zero for agents in a scene without obstacles.
    """
    # f_αB = U⁰ e^{−d/R} η_αB
    force = U0 * torch.exp(-nearest.distance / R).unsqueeze(-1) * nearest.direction
    return _masked(force, agent_mask & nearest.found)


def anisotropy(direction_from_neighbour: Tensor, heading: Tensor, lambda_: float) -> Tensor:
    """Anisotropy weight of Eq. 5: F_αβ = λ + (1 − λ)(1 + cos φ_αβ) / 2.

    cos φ_αβ = η_βα · e_α, the cosine between the walking direction and the direction from α to
    β: a neighbour straight ahead weighs 1, one straight behind weighs λ.

    Args:
        direction_from_neighbour: (..., 2) η_αβ, the unit vector from β to α.
        heading: (..., 2) e_α, broadcastable to the first argument.
    """
    cos_phi = -(direction_from_neighbour * heading).sum(-1)
    return lambda_ + (1.0 - lambda_) * (1.0 + cos_phi) / 2.0


def pedestrian_repulsion_pairs(
    pairs: PairGeometry, heading: Tensor, V0: float, sigma: float, lambda_: float
) -> Tensor:
    """Repulsion on α from each other pedestrian β, Eqs. 4–6 (not yet summed).

    f_αβ = V⁰ exp(−d_αβ / σ) η_αβ F_αβ, which Eq. 6 expands as
    V⁰ e^{−d/σ} η_αβ (A1 + A2 cos φ_αβ) with A1 = λ + (1 − λ)/2 and A2 = (1 − λ)/2.

    Args:
        pairs: all-pairs geometry; heading: (S, A, 2) e_α.

    Returns:
        (S, A, A, 2): entry [s, α, β] is the force β exerts on α [m/s²]; zero for invalid pairs.
    """
    weight = anisotropy(pairs.direction, heading[:, :, None, :], lambda_)
    magnitude = V0 * torch.exp(-pairs.distance / sigma) * weight
    force = magnitude.unsqueeze(-1) * pairs.direction
    return torch.where(pairs.valid.unsqueeze(-1), force, torch.zeros_like(force))


def pedestrian_repulsion(
    pairs: PairGeometry,
    heading: Tensor,
    V0: float,
    sigma: float,
    lambda_: float,
    neighbour_limit: int | None = None,
) -> Tensor:
    """Total repulsion from other pedestrians, Σ_β f_αβ of Eq. 10.

    Args:
        pairs: all-pairs geometry; heading: (S, A, 2) e_α.
        neighbour_limit: sum only the ``neighbour_limit`` nearest neighbours (the network sees
            nine); None sums over everyone (the simulator).

    Returns:
        (S, A, 2) [m/s²].
    """
    per_pair = pedestrian_repulsion_pairs(pairs, heading, V0, sigma, lambda_)
    if neighbour_limit is None:
        return per_pair.sum(dim=2)
    nearest = nearest_neighbours(pairs, neighbour_limit)
    chosen = torch.gather(per_pair, 2, nearest.index.unsqueeze(-1).expand(-1, -1, -1, 2))
    return torch.where(nearest.valid.unsqueeze(-1), chosen, torch.zeros_like(chosen)).sum(dim=2)


class GroupForce(NamedTuple):
    """The two parts of the group force, Eq. 7: f_group = f_vis + f_att, each (S, A, 2) [m/s²]."""

    vis: Tensor
    att: Tensor

    @property
    def total(self) -> Tensor:
        return self.vis + self.att


def group_force(
    pos: Tensor,
    heading: Tensor,
    desired_speed: Tensor,
    groups: GroupGeometry,
    S_vis: float,
    S_att: float,
    fov_half_angle_rad: float,
    eps: float,
) -> GroupForce:
    """Group force of Eqs. 7–9 (Moussaïd et al. 2010).

    Gaze, Eq. 8: f_vis = −S_vis θ V_desired, with V_desired = v⁰_α e_α and θ the rotation that
    brings the centroid of the *other* members into the field of view. The paper prints
    S_vis θ V_desired; Moussaïd et al. write the minus sign, and with it the force slows a walker
    who has to turn its head back to see its group, so the others catch up. S_vis ≥ 0 here.

    Attraction, Eq. 9: f_att = S_att n(A, C) when |C − x_α| ≥ d = (N − 1)/2 m and
    V_desired ≠ 0, else 0; C is the centroid of all N members (the agent included) and n the
    unit vector from the agent to it.

    Agents outside a group, or whose group has no other real member, get zero.

    Args:
        pos: (S, A, 2) [m]; heading: (S, A, 2) unit e_α; desired_speed: (S, A) v⁰ [m/s].
        groups: from :func:`~sfmgnet.physics.geometry.group_geometry`.
    """
    desired_velocity = desired_speed.unsqueeze(-1) * heading
    towards_others, _ = unit_and_norm(groups.others_centroid - pos, eps)
    theta = rotation_into_view(heading, towards_others, fov_half_angle_rad)
    # f_vis = −S_vis θ V_desired
    vis = -S_vis * theta.unsqueeze(-1) * desired_velocity
    towards_centroid, centroid_distance = unit_and_norm(groups.centroid - pos, eps)
    threshold_m = (groups.size - 1.0) / 2.0
    attracted = (centroid_distance >= threshold_m) & (desired_speed > 0)
    # f_att = S_att n(A, C) when dist(A, C) ≥ (N − 1)/2
    att = S_att * towards_centroid
    return GroupForce(
        vis=_masked(vis, groups.in_group),
        att=_masked(att, groups.in_group & attracted),
    )


class SFMGForces(NamedTuple):
    """Every component of the total acceleration of Eq. 10, each (S, A, 2) [m/s²]."""

    goal: Tensor
    obstacle: Tensor
    pedestrian: Tensor
    group: Tensor
    noise: Tensor

    @property
    def total(self) -> Tensor:
        """dv/dt of Eq. 10: the sum of the components."""
        return self.goal + self.obstacle + self.pedestrian + self.group + self.noise

    def stacked(self) -> Tensor:
        """(S, A, 5, 2) in the order of ``contract.FORCE_COMPONENTS``."""
        return torch.stack([self.goal, self.obstacle, self.pedestrian, self.group, self.noise], 2)


class Obstacles(NamedTuple):
    """Static obstacles of each scene, padded with masks.

    Attributes:
        segments: (S, M, 2, 2) [m]; segment_mask: (S, M) bool.
        circles: (S, C, 3) ``(x, y, radius)`` [m]; circle_mask: (S, C) bool.
    """

    segments: Tensor
    segment_mask: Tensor
    circles: Tensor
    circle_mask: Tensor

    @classmethod
    def of_inputs(cls, inputs: Mapping[str, Tensor]) -> Obstacles:
        """The obstacles of a batch in the graph's input format (``segments``,
        ``segment_mask``, ``circles``, ``circle_mask``; sfmgnet/engine_contract.py)."""
        return cls(inputs["segments"], inputs["segment_mask"], inputs["circles"],
                   inputs["circle_mask"])

    @staticmethod
    def empty(n_scenes: int, dtype: torch.dtype = torch.float32) -> Obstacles:
        """Scenes without any obstacle (M = C = 0)."""
        return Obstacles(
            segments=torch.zeros(n_scenes, 0, 2, 2, dtype=dtype),
            segment_mask=torch.zeros(n_scenes, 0, dtype=torch.bool),
            circles=torch.zeros(n_scenes, 0, 3, dtype=dtype),
            circle_mask=torch.zeros(n_scenes, 0, dtype=torch.bool),
        )


def sfmg_forces(
    pos: Tensor,
    vel: Tensor,
    goal: Tensor,
    desired_speed: Tensor,
    agent_mask: Tensor,
    group_id: Tensor,
    obstacles: Obstacles,
    params: SFMGParams,
    noise: Tensor | None = None,
    neighbour_limit: int | None = None,
) -> SFMGForces:
    """All components of Eq. 10 for a batch of scenes.

    Args:
        pos: (S, A, 2) [m]; vel: (S, A, 2) [m/s]; goal: (S, A, 2) goal points [m].
        desired_speed: (S, A) v⁰ [m/s]; agent_mask: (S, A) bool.
        group_id: (S, A) int, −1 for none.
        obstacles: the scenes' static obstacles.
        params: force parameters.
        noise: (S, A, 2) fluctuation ξ [m/s²] drawn by the caller; None means zero.
        neighbour_limit: see :func:`pedestrian_repulsion`.
    """
    eps = params.distance_eps_m
    heading = desired_direction(pos, goal, eps)
    nearest = nearest_obstacle_point(
        pos, obstacles.segments, obstacles.segment_mask, obstacles.circles, obstacles.circle_mask,
        eps,
    )
    pairs = pair_geometry(pos, agent_mask, eps)
    groups = group_geometry(pos, agent_mask, group_id)
    goal_force = goal_acceleration(vel, heading, desired_speed, agent_mask, params.tau)
    obstacle_force = obstacle_repulsion(nearest, agent_mask, params.U0, params.R)
    pedestrian_force = pedestrian_repulsion(
        pairs, heading, params.V0, params.sigma, params.lambda_, neighbour_limit
    )
    group = group_force(
        pos, heading, desired_speed, groups, params.S_vis, params.S_att,
        params.fov_half_angle_rad, eps,
    ).total
    noise_force = torch.zeros_like(pos) if noise is None else _masked(noise, agent_mask)
    return SFMGForces(goal_force, obstacle_force, pedestrian_force, group, noise_force)


#: The goal used by :func:`social_accelerations` lies ``GOAL_DISTANCE_M`` along the heading;
#: only its direction matters to the social forces.


def social_accelerations(pos: Tensor, previous: Tensor, mask: Tensor, group_id: Tensor,
                         obstacles: Obstacles, step_s: float, params: SFMGParams) -> Tensor:
    """Obstacle + pedestrian + group accelerations of Eq. 10 from two observed snapshots, with
    no goal: the velocity is (pos − previous) / step, the desired direction the heading and the
    desired speed the speed.

    Args:
        pos, previous: (S, A, 2) positions now and one step before [m]; mask: (S, A) bool,
            agents seen at both.

    Returns:
        (S, A, 2) [m/s²], zero where ``mask`` is False.
    """
    vel = torch.where(mask[..., None], (pos - previous) / step_s, 0.0)
    speed = torch.linalg.vector_norm(vel, dim=-1)
    heading = vel / speed.clamp_min(1e-9)[..., None]
    forces = sfmg_forces(pos, vel, pos + GOAL_DISTANCE_M * heading, speed, mask, group_id,
                         obstacles, params)
    return forces.obstacle + forces.pedestrian + forces.group
