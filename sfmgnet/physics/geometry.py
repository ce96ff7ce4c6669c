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

from sfmgnet.physics.planar import PlanarVector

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
    norm = torch.linalg.vector_norm(vec, dim=-1, keepdim=True)
    return vec / norm.clamp_min(eps), norm.squeeze(-1)  # (the squeeze is dropped if unused)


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


class PreparedObstacles(NamedTuple):
    """Obstacles laid out once for many nearest-point queries (a rollout's 48 steps), their
    vectors as components (:class:`~sfmgnet.physics.planar.PlanarVector`: every op of a query
    then runs along rows of candidates, not in runs of two).

    Attributes:
        segment_start: (S, 1, M) each, first end point a [m]; segment_along: (S, 1, M) each,
            b − a [m].
        segment_inv_length_sq: (S, 1, M) 1 / |b − a|² [1/m²] (floored length, so a degenerate
            segment acts as its single point).
        circle_centre: (S, 1, C + 1) each [m]; circle_radius: (S, 1, C + 1) [m]; the extra
            circle is an always-masked sentinel that keeps the candidate axis non-empty when a
            scene has no obstacle (M = C = 0), so min and argmin stay defined.
        valid: (S, 1, M + C + 1) bool per candidate (segments, then circles, then the sentinel).
    """

    segment_start: PlanarVector
    segment_along: PlanarVector
    segment_inv_length_sq: Tensor
    circle_centre: PlanarVector
    circle_radius: Tensor
    valid: Tensor


def prepare_obstacles(segments: Tensor, segment_mask: Tensor, circles: Tensor,
                      circle_mask: Tensor) -> PreparedObstacles:
    """Lay out segments (S, M, 2, 2) and circles (S, C, 3) ``(x, y, r)`` [m], with their masks
    (S, M) and (S, C), for :func:`nearest_prepared_obstacle`."""
    start = PlanarVector(segments[:, None, :, 0, 0], segments[:, None, :, 0, 1])
    along = PlanarVector(segments[:, None, :, 1, 0] - start.x,
                         segments[:, None, :, 1, 1] - start.y)
    length_sq = along.dot(along).clamp_min(DEFAULT_EPS_M**2)
    sentinel = torch.zeros((circles.shape[0], 1, 3), dtype=circles.dtype,
                           device=circles.device)
    padded = torch.cat([circles, sentinel], dim=1)
    valid = torch.cat([segment_mask, circle_mask, sentinel[..., 0] != 0], dim=1)
    return PreparedObstacles(start, along, 1.0 / length_sq,
                             PlanarVector(padded[:, None, :, 0], padded[:, None, :, 1]),
                             padded[:, None, :, 2], valid[:, None, :])


def nearest_prepared_obstacle(pos: Tensor, obstacles: PreparedObstacles,
                              eps: float = DEFAULT_EPS_M) -> NearestObstacle:
    """Nearest point over all segment and circle obstacles of each scene (input to Eq. 3).

    Segment: the closest point a + t (b − a), t = clamp((p − a)·(b − a) / |b − a|², 0, 1).
    Circle: η points from the centre to the agent and the distance is |p − c| − r floored at
    0: an agent inside a circle counts as touching it (its repulsion is capped at U0), with the
    direction that leads out, and its nearest point is where it stands.

    Args:
        pos: (S, A, 2) agent positions [m]; obstacles: from :func:`prepare_obstacles`.
    """
    here = PlanarVector(pos[:, :, 0:1], pos[:, :, 1:2])  # (S, A, 1) each
    start, along = obstacles.segment_start, obstacles.segment_along
    relative = PlanarVector(here.x - start.x, here.y - start.y)  # (S, A, M) each
    t = (relative.dot(along) * obstacles.segment_inv_length_sq).clamp(0.0, 1.0)
    segment_offset = PlanarVector(relative.x - t * along.x, relative.y - t * along.y)
    centre = obstacles.circle_centre
    circle_offset = PlanarVector(here.x - centre.x, here.y - centre.y)  # (S, A, C + 1) each
    circle_distance = (circle_offset.norm() - obstacles.circle_radius).clamp_min(0.0)
    distances = torch.cat([segment_offset.norm(), circle_distance], dim=2)
    best_distance, best_index = torch.where(obstacles.valid, distances, torch.inf).min(dim=2)
    found = best_distance < torch.inf
    pick = best_index.unsqueeze(2)

    def chosen(segment: Tensor, circle: Tensor) -> Tensor:  # the best candidate's component
        return torch.gather(torch.cat([segment, circle], dim=2), 2, pick).squeeze(2)

    direction = PlanarVector(chosen(segment_offset.x, circle_offset.x),
                             chosen(segment_offset.y, circle_offset.y)).unit(eps)
    distance = torch.where(found, best_distance, 0.0)
    direction_xy = torch.where(found.unsqueeze(-1), direction.stacked(), 0.0)
    return NearestObstacle(point=pos - direction_xy * distance.unsqueeze(-1), distance=distance,
                           direction=direction_xy, found=found)


def nearest_obstacle_point(
    pos: Tensor,
    segments: Tensor,
    segment_mask: Tensor,
    circles: Tensor,
    circle_mask: Tensor,
    eps: float = DEFAULT_EPS_M,
) -> NearestObstacle:
    """:func:`nearest_prepared_obstacle` for one query.

    Zero obstacles (M = C = 0, or every mask False) are allowed: ``found`` is then False and the
    other outputs are zeros that callers must mask.

    Args:
        pos: (S, A, 2) agent positions [m].
        segments: (S, M, 2, 2) segments [m]; segment_mask: (S, M) bool.
        circles: (S, C, 3) circles ``(x, y, radius)`` [m]; circle_mask: (S, C) bool.
    """
    return nearest_prepared_obstacle(
        pos, prepare_obstacles(segments, segment_mask, circles, circle_mask), eps)


def _not_self(per_agent: Tensor) -> Tensor:
    """(A, A) bool, False on the diagonal, for a tensor whose axis 1 is the agents. Built from
    an index comparison rather than ``torch.eye``: ONNX Runtime has no boolean EyeLike."""
    index = torch.arange(per_agent.shape[1], device=per_agent.device)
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
    return PairGeometry(offset, distance, direction, pair_mask(agent_mask))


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


def pair_mask(agent_mask: Tensor) -> Tensor:
    """(S, A, A) bool: both agents real and distinct (the ``valid`` of :class:`PairGeometry`)."""
    return agent_mask[:, :, None] & agent_mask[:, None, :] & _not_self(agent_mask)[None]


def slot_padding(agent_mask: Tensor, k: int, dtype: torch.dtype) -> Tensor:
    """(S, A, k) of +inf: candidates appended to every agent's pair distances so that a top-k
    never asks for more than exist (scenes with fewer than k others)."""
    return torch.full_like(agent_mask[:, :, None].expand(-1, -1, k), torch.inf, dtype=dtype)


def neighbour_slots(pos: Tensor, pairs_valid: Tensor, padding: Tensor,
                    eps: float = DEFAULT_EPS_M) -> Neighbours:
    """The k nearest valid neighbours of every agent from positions alone (the network's
    neighbour features); k is ``padding``'s last size. Equal to
    ``nearest_neighbours(pair_geometry(pos, mask), k)``, computing directions only for the k.

    Args:
        pos: (S, A, 2) [m]; pairs_valid: (S, A, A) from :func:`pair_mask`; padding: from
            :func:`slot_padding`.
    """
    # On components, (S, A, A) each (see PlanarVector): elementwise ops then run over rows of
    # A values, where a (..., 2)-last layout makes ONNX Runtime broadcast in runs of two.
    offset = PlanarVector(pos[:, :, None, 0] - pos[:, None, :, 0],  # x_α − x_β
                          pos[:, :, None, 1] - pos[:, None, :, 1])
    ranked = torch.cat([torch.where(pairs_valid, offset.norm(), torch.inf), padding], dim=2)
    distance, index = torch.topk(ranked, padding.shape[-1], dim=2, largest=False, sorted=True)
    valid = distance < torch.inf
    index = torch.where(valid, index, 0)
    distance = torch.where(valid, distance, 0.0)
    floor = distance.clamp_min(eps)

    def direction_of(component: Tensor) -> Tensor:  # the chosen offsets over their length
        return torch.where(valid, torch.gather(component, 2, index) / floor, 0.0)

    direction = PlanarVector(direction_of(offset.x), direction_of(offset.y))
    return Neighbours(index=index, distance=distance, direction=direction.stacked(),
                      valid=valid)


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


class GroupMembership(NamedTuple):
    """Who is grouped with whom: fixed while a scene is rolled out.

    Attributes:
        size: (S, A) real members of the agent's group, itself included (0 if none).
        in_group: (S, A) bool: real and its group has at least two real members.
        centroid_weights: (S, A, A) row α: 1/|G| on every member of α's group (zeros if none).
        others_weights: (S, A, A) row α: 1/(|G| − 1) on the other members.
    """

    size: Tensor
    in_group: Tensor
    centroid_weights: Tensor
    others_weights: Tensor


def group_membership(agent_mask: Tensor, group_id: Tensor, dtype: torch.dtype) -> GroupMembership:
    """Group sizes and centroid weights.

    Args:
        agent_mask: (S, A) bool; group_id: (S, A) integer group of each agent, ``-1``
            (``contract.NO_GROUP``) for none.
    """
    member = agent_mask & (group_id >= 0)
    same = member[:, :, None] & member[:, None, :] & (group_id[:, :, None] == group_id[:, None, :])
    weight_all = same.to(dtype)
    weight_others = (same & _not_self(agent_mask)[None]).to(dtype)
    size = weight_all.sum(-1)
    n_others = weight_others.sum(-1)
    # C = Σ_β∈G x_β / |G|; counts floored at 1 for agents outside any group (masked later).
    return GroupMembership(
        size=size,
        in_group=member & (n_others > 0),
        centroid_weights=weight_all / size.clamp_min(1.0).unsqueeze(-1),
        others_weights=weight_others / n_others.clamp_min(1.0).unsqueeze(-1),
    )


def group_centroids(pos: Tensor, membership: GroupMembership) -> GroupGeometry:
    """Centroids of every agent's group at positions ``pos`` (S, A, 2) [m]."""
    return GroupGeometry(
        size=membership.size,
        in_group=membership.in_group,
        centroid=torch.matmul(membership.centroid_weights, pos),
        others_centroid=torch.matmul(membership.others_weights, pos),
    )


def group_geometry(pos: Tensor, agent_mask: Tensor, group_id: Tensor) -> GroupGeometry:
    """Group sizes and centroids (:func:`group_centroids` of :func:`group_membership`).

    Args:
        pos: (S, A, 2) positions [m]; agent_mask: (S, A) bool.
        group_id: (S, A) integer group of each agent, ``-1`` (``contract.NO_GROUP``) for none.
    """
    return group_centroids(pos, group_membership(agent_mask, group_id, pos.dtype))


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
    # ONNX Runtime has no double Acos kernel: acos runs in float32 (θ₀), then one correction in
    # the input's dtype from the sine as well as the cosine, θ = θ₀ + sin(θ − θ₀) with
    # sin(θ − θ₀) = |h × t| cos θ₀ − (h · t) sin θ₀. It is well conditioned everywhere, at 0
    # and π too, where acos of a float32 cosine is off by up to 3.5e-4 rad; what remains is
    # (θ − θ₀)³/6 < 1e-11 rad, so torch and ONNX Runtime agree although their float32 acos
    # kernels may differ by an ulp. θ₀ carries no gradient (acos' derivative is infinite at 0
    # and π, where a walker heading straight at its group is): the correction carries the
    # exact derivative, |h × t|' cos θ₀ − (h · t)' sin θ₀, so training through a rollout gets
    # finite gradients.
    angle = torch.acos(cos_angle.detach().to(torch.float32)).to(cos_angle.dtype)
    # h × t = h · (t_y, −t_x), the quarter turn as one constant matmul.
    quarter_turn = torch.tensor([[0.0, -1.0], [1.0, 0.0]], dtype=cos_angle.dtype,
                                device=cos_angle.device)
    sin_angle = (heading * torch.matmul(target_direction, quarter_turn)).sum(-1).abs()
    angle = angle + (sin_angle * torch.cos(angle) - cos_angle * torch.sin(angle))
    return torch.relu(angle - fov_half_angle_rad)
