"""Geometry the forces are built from: nearest obstacle points, neighbours, group centroids, θ.

The one place each of these is computed. The simulator, the network's features and the
exported rollout all call these functions, batched over scenes ``S`` and agents ``A`` with
boolean masks for padding. Everything is written with ops ONNX can express: no ``.item()``, no
numpy, no Python branching on tensor values; a missing thing is a mask, never a magic number.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

#: Smallest length used when normalising a vector [m]: keeps unit vectors finite when two points
#: coincide (the direction is then arbitrary and the callers mask it out).
DEFAULT_EPS_M = 1e-6


def unit_and_norm(vec: Tensor, eps: float = DEFAULT_EPS_M) -> tuple[Tensor, Tensor]:
    """Split vectors into unit direction and length.

    Args:
        vec: (..., 2) vectors.
        eps: the length is floored at ``eps`` before dividing so a zero vector yields a
            zero direction instead of NaN.

    Returns:
        (unit (..., 2), norm (...)): ``unit = vec / max(|vec|, eps)``, ``norm = |vec|``.
    """
    norm = torch.linalg.vector_norm(vec, dim=-1)
    unit = vec / norm.clamp_min(eps).unsqueeze(-1)
    return unit, norm


class NearestObstacle(NamedTuple):
    """The nearest obstacle point of each agent.

    Attributes:
        point: (S, A, 2) nearest point on any obstacle [m].
        distance: (S, A) distance from the agent to that point [m] (0 inside a circle).
        direction: (S, A, 2) unit vector from the obstacle point to the agent (η_αB in Eq. 3).
        found: (S, A) bool, False where the scene has no obstacle at all.
    """

    point: Tensor
    distance: Tensor
    direction: Tensor
    found: Tensor


def closest_points_on_segments(pos: Tensor, segments: Tensor) -> Tensor:
    """Closest point of every segment to every agent.

    Args:
        pos: (S, A, 2) agent positions [m].
        segments: (S, M, 2, 2) segment end points ``[..., 0, :]`` and ``[..., 1, :]`` [m].

    Returns:
        (S, A, M, 2) closest points [m].
    """
    start = segments[:, None, :, 0, :]  # (S, 1, M, 2)
    along = segments[:, None, :, 1, :] - start  # (S, 1, M, 2)
    # t = clamp(((p − a)·(b − a)) / |b − a|², 0, 1); a degenerate segment (|b − a| = 0) has
    # its single point as closest point, which the floored denominator gives (t = 0).
    length_sq = (along * along).sum(-1).clamp_min(DEFAULT_EPS_M**2)
    t = (((pos[:, :, None, :] - start) * along).sum(-1) / length_sq).clamp(0.0, 1.0)
    return start + t.unsqueeze(-1) * along


def closest_points_on_circles(pos: Tensor, circles: Tensor, eps: float = DEFAULT_EPS_M) -> Tensor:
    """Closest point of every circle's rim to every agent.

    Args:
        pos: (S, A, 2) agent positions [m].
        circles: (S, C, 3) circles as ``(x, y, radius)`` [m].

    Returns:
        (S, A, C, 2) closest rim points [m]; an agent inside a circle gets the rim point along
        the ray from the centre through the agent.
    """
    centre = circles[:, None, :, 0:2]
    radius = circles[:, None, :, 2:3]
    # q = c + r (p − c) / |p − c|
    direction, _ = unit_and_norm(pos[:, :, None, :] - centre, eps)
    return centre + radius * direction


def nearest_obstacle_point(
    pos: Tensor,
    segments: Tensor,
    segment_mask: Tensor,
    circles: Tensor,
    circle_mask: Tensor,
    eps: float = DEFAULT_EPS_M,
) -> NearestObstacle:
    """Nearest point over all segment and circle obstacles of each scene (input to Eq. 3).

    Zero obstacles (M = C = 0, or every mask False) are allowed: ``found`` is then False and the
    other outputs are zeros that callers must mask.

    Args:
        pos: (S, A, 2) agent positions [m].
        segments: (S, M, 2, 2) segments [m]; segment_mask: (S, M) bool.
        circles: (S, C, 3) circles ``(x, y, radius)`` [m]; circle_mask: (S, C) bool.

    Returns:
        NearestObstacle with point, distance, direction (from the obstacle to the agent), found.
    """
    n_scenes, n_agents = pos.shape[0], pos.shape[1]
    on_segments = closest_points_on_segments(pos, segments)  # (S, A, M, 2)
    on_circles = closest_points_on_circles(pos, circles, eps)  # (S, A, C, 2)
    segment_direction, segment_distance = unit_and_norm(pos[:, :, None, :] - on_segments, eps)
    # For a circle, η points from the centre to the agent and the distance is |p − c| − r,
    # floored at 0: an agent inside a circle counts as touching it (its repulsion is capped at
    # U0), with the direction that leads out.
    circle_direction, centre_distance = unit_and_norm(
        pos[:, :, None, :] - circles[:, None, :, 0:2], eps
    )
    circle_distance = (centre_distance - circles[:, None, :, 2]).clamp_min(0.0)
    # One always-masked candidate keeps the candidate axis non-empty when a scene has no
    # obstacle, so min/argmin stay defined; it can never be chosen while another is valid.
    sentinel_point = pos[:, :, None, :]
    sentinel_distance = torch.zeros_like(pos[..., :1])  # (S, A, 1)
    points = torch.cat([on_segments, on_circles, sentinel_point], dim=2)  # (S, A, M+C+1, 2)
    directions = torch.cat(
        [segment_direction, circle_direction, torch.zeros_like(sentinel_point)], dim=2
    )
    distances = torch.cat([segment_distance, circle_distance, sentinel_distance], dim=2)
    valid = torch.cat(
        [
            segment_mask[:, None, :].expand(n_scenes, n_agents, -1),
            circle_mask[:, None, :].expand(n_scenes, n_agents, -1),
            torch.zeros_like(sentinel_distance, dtype=torch.bool),
        ],
        dim=2,
    )
    masked = torch.where(valid, distances, torch.full_like(distances, torch.inf))
    best_distance, best_index = masked.min(dim=2)
    found = valid.any(dim=2)
    pick = best_index[:, :, None, None].expand(-1, -1, 1, 2)
    point = torch.gather(points, 2, pick).squeeze(2)
    direction = torch.gather(directions, 2, pick).squeeze(2)
    return NearestObstacle(
        point=torch.where(found.unsqueeze(-1), point, torch.zeros_like(point)),
        distance=torch.where(found, best_distance, torch.zeros_like(best_distance)),
        direction=torch.where(found.unsqueeze(-1), direction, torch.zeros_like(direction)),
        found=found,
    )


def _not_self(pos: Tensor) -> Tensor:
    """(A, A) bool, False on the diagonal. Built from an index comparison rather than
    ``torch.eye``: ONNX Runtime has no boolean EyeLike."""
    index = torch.arange(pos.shape[1], device=pos.device)
    return index[:, None] != index[None, :]


class PairGeometry(NamedTuple):
    """Geometry of every ordered agent pair (α, β) of a scene.

    Attributes:
        offset: (S, A, A, 2) ``x_α − x_β`` [m], i.e. pointing from β to α.
        distance: (S, A, A) ``|x_α − x_β|`` [m].
        direction: (S, A, A, 2) unit vector from β to α (η_αβ of Eq. 4).
        valid: (S, A, A) bool: both agents real and α ≠ β.
    """

    offset: Tensor
    distance: Tensor
    direction: Tensor
    valid: Tensor


def pair_geometry(pos: Tensor, agent_mask: Tensor, eps: float = DEFAULT_EPS_M) -> PairGeometry:
    """Offsets, distances and directions between all agents of each scene.

    Args:
        pos: (S, A, 2) positions [m]; agent_mask: (S, A) bool.
    """
    offset = pos[:, :, None, :] - pos[:, None, :, :]
    direction, distance = unit_and_norm(offset, eps)
    valid = agent_mask[:, :, None] & agent_mask[:, None, :] & _not_self(pos)[None]
    return PairGeometry(offset, distance, direction, valid)


class Neighbours(NamedTuple):
    """The K nearest neighbours of each agent, ranked by distance (nearest first).

    Attributes:
        index: (S, A, K) agent index of each neighbour (0 where ``valid`` is False).
        distance: (S, A, K) distance to it [m] (0 where invalid).
        direction: (S, A, K, 2) unit vector from the neighbour to the agent (0 where invalid).
        valid: (S, A, K) bool.
    """

    index: Tensor
    distance: Tensor
    direction: Tensor
    valid: Tensor


def nearest_neighbours(pairs: PairGeometry, k: int) -> Neighbours:
    """Select the ``k`` nearest valid neighbours of every agent (the net3_1..net3_k inputs).

    When a scene has fewer than ``k`` other agents, the missing slots are invalid.

    Args:
        pairs: geometry of all pairs from :func:`pair_geometry`.
        k: number of neighbour slots (the paper uses 9).
    """
    if k < 1:
        raise ValueError(f"nearest_neighbours: k must be >= 1, got {k}")
    n_scenes, n_agents = pairs.distance.shape[0], pairs.distance.shape[1]
    ranked = torch.where(pairs.valid, pairs.distance, torch.full_like(pairs.distance, torch.inf))
    # Pad the candidate axis with always-invalid slots so topk never asks for more than exist.
    pad = torch.full((n_scenes, n_agents, k), torch.inf, dtype=ranked.dtype, device=ranked.device)
    ranked = torch.cat([ranked, pad], dim=2)
    distance, index = torch.topk(ranked, k, dim=2, largest=False, sorted=True)
    valid = torch.isfinite(distance)
    index = torch.where(valid, index, torch.zeros_like(index))
    direction = torch.gather(pairs.direction, 2, index.unsqueeze(-1).expand(-1, -1, -1, 2))
    return Neighbours(
        index=index,
        distance=torch.where(valid, distance, torch.zeros_like(distance)),
        direction=torch.where(valid.unsqueeze(-1), direction, torch.zeros_like(direction)),
        valid=valid,
    )


class GroupGeometry(NamedTuple):
    """Group quantities of each agent (inputs to Eqs. 7–9).

    Attributes:
        size: (S, A) number of real members of the agent's group, itself included (0 if none).
        in_group: (S, A) bool: the agent is real and its group has at least two real members.
        centroid: (S, A, 2) centroid C_i of all members, the agent included [m].
        others_centroid: (S, A, 2) centroid of the other members [m].
    """

    size: Tensor
    in_group: Tensor
    centroid: Tensor
    others_centroid: Tensor


def group_geometry(pos: Tensor, agent_mask: Tensor, group_id: Tensor) -> GroupGeometry:
    """Group sizes and centroids.

    Args:
        pos: (S, A, 2) positions [m]; agent_mask: (S, A) bool.
        group_id: (S, A) integer group of each agent, ``-1`` (``contract.NO_GROUP``) for none.
    """
    member = agent_mask & (group_id >= 0)
    same = member[:, :, None] & member[:, None, :] & (group_id[:, :, None] == group_id[:, None, :])
    others = same & _not_self(pos)[None]
    weight_all = same.to(pos.dtype)
    weight_others = others.to(pos.dtype)
    size = weight_all.sum(-1)
    n_others = weight_others.sum(-1)
    # C = Σ_β∈G x_β / |G|; the count is floored at 1 for agents outside any group (masked later).
    centroid = torch.einsum("sab,sbd->sad", weight_all, pos) / size.clamp_min(1.0).unsqueeze(-1)
    others_centroid = torch.einsum("sab,sbd->sad", weight_others, pos) / n_others.clamp_min(
        1.0
    ).unsqueeze(-1)
    return GroupGeometry(
        size=size,
        in_group=member & (n_others > 0),
        centroid=centroid,
        others_centroid=others_centroid,
    )


def rotation_into_view(
    heading: Tensor, target_direction: Tensor, fov_half_angle_rad: float
) -> Tensor:
    """Minimum rotation θ that brings a target direction into the field of view (Eq. 8's θ).

    θ = max(0, ∠(heading, target) − half-angle), after Moussaïd et al. (2010).

    Args:
        heading: (..., 2) unit gaze direction (the desired direction e_α).
        target_direction: (..., 2) unit direction towards the target (the other members'
            centroid).
        fov_half_angle_rad: half-angle of the field of view [rad].

    Returns:
        (...) θ [rad], in [0, π − half-angle].
    """
    # The cosine is clamped into [−1, 1]: rounding can push a dot of unit vectors just past it,
    # where acos is NaN.
    cos_angle = (heading * target_direction).sum(-1).clamp(-1.0, 1.0)
    return torch.relu(torch.acos(cos_angle) - fov_half_angle_rad)
