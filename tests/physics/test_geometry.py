"""Geometry helpers: nearest obstacle point, neighbours, centroids, field-of-view rotation."""

from __future__ import annotations

import math

import torch

from sfmgnet.physics.geometry import (
    group_geometry,
    nearest_neighbours,
    nearest_obstacle_point,
    pair_geometry,
    rotation_into_view,
)


def test_nearest_obstacle_point_over_segments_and_circles_with_masks():
    pos = torch.tensor([[[0.0, 0.0], [4.0, 0.0]]])
    segments = torch.tensor([[[[-1.0, 1.0], [1.0, 1.0]], [[-1.0, -0.2], [1.0, -0.2]]]])
    circles = torch.tensor([[[4.0, 2.0, 1.0]]])
    near = nearest_obstacle_point(pos, segments, torch.tensor([[True, False]]), circles,
                                  torch.tensor([[True]]))
    # Agent 0: the masked segment at 0.2 m is ignored; the wall at 1 m is nearest.
    torch.testing.assert_close(near.point[0, 0], torch.tensor([0.0, 1.0]))
    torch.testing.assert_close(near.distance[0, 0], torch.tensor(1.0))
    torch.testing.assert_close(near.direction[0, 0], torch.tensor([0.0, -1.0]))
    # Agent 1: the circle's rim at (4, 1), 1 m away, beats the segment's end at (1, 1).
    torch.testing.assert_close(near.point[0, 1], torch.tensor([4.0, 1.0]))
    torch.testing.assert_close(near.distance[0, 1], torch.tensor(1.0))
    assert near.found.all()


def test_agent_inside_a_circle_touches_it_and_is_pushed_out():
    near = nearest_obstacle_point(
        torch.tensor([[[0.2, 0.0]]]), torch.zeros(1, 0, 2, 2), torch.zeros(1, 0, dtype=torch.bool),
        torch.tensor([[[0.0, 0.0, 1.0]]]), torch.tensor([[True]]),
    )
    assert near.distance[0, 0] == 0
    torch.testing.assert_close(near.direction[0, 0], torch.tensor([1.0, 0.0]))


def test_no_obstacles_at_all():
    near = nearest_obstacle_point(
        torch.zeros(2, 3, 2), torch.zeros(2, 0, 2, 2), torch.zeros(2, 0, dtype=torch.bool),
        torch.zeros(2, 0, 3), torch.zeros(2, 0, dtype=torch.bool),
    )
    assert not near.found.any()
    assert torch.all(near.distance == 0) and torch.all(near.direction == 0)


def test_degenerate_segment_is_a_point():
    near = nearest_obstacle_point(
        torch.tensor([[[0.0, 0.0]]]), torch.tensor([[[[3.0, 4.0], [3.0, 4.0]]]]),
        torch.tensor([[True]]), torch.zeros(1, 0, 3), torch.zeros(1, 0, dtype=torch.bool),
    )
    torch.testing.assert_close(near.distance[0, 0], torch.tensor(5.0))
    torch.testing.assert_close(near.direction[0, 0], torch.tensor([-0.6, -0.8]))


def test_nearest_neighbours_rank_and_pad():
    pos = torch.tensor([[[0.0, 0.0], [3.0, 0.0], [1.0, 0.0], [0.0, 2.0], [0.5, 0.0]]])
    mask = torch.tensor([[True, True, True, True, False]])
    near = nearest_neighbours(pair_geometry(pos, mask), k=4)
    assert near.index[0, 0].tolist()[:3] == [2, 3, 1]  # the masked agent at 0.5 m is skipped
    assert near.valid[0, 0].tolist() == [True, True, True, False]
    torch.testing.assert_close(near.distance[0, 0], torch.tensor([1.0, 2.0, 3.0, 0.0]))
    torch.testing.assert_close(near.direction[0, 0, 0], torch.tensor([-1.0, 0.0]))
    assert not near.valid[0, 4].any()  # padding has no neighbours


def test_group_geometry_centroids():
    pos = torch.tensor([[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [9.0, 9.0]]])
    groups = group_geometry(pos, torch.ones(1, 4, dtype=torch.bool), torch.tensor([[0, 0, 0, -1]]))
    assert groups.size[0].tolist() == [3.0, 3.0, 3.0, 0.0]
    assert groups.in_group[0].tolist() == [True, True, True, False]
    torch.testing.assert_close(groups.centroid[0, 0], torch.tensor([4 / 3, 2 / 3]))
    torch.testing.assert_close(groups.others_centroid[0, 0], torch.tensor([2.0, 1.0]))


def test_rotation_into_view():
    heading = torch.tensor([[1.0, 0.0]] * 4)
    target = torch.tensor([[0.0, 1.0], [-1.0, 0.0], [-1.0, -1.0], [1.0, 0.0]])
    target = target / torch.linalg.vector_norm(target, dim=-1, keepdim=True)
    theta = rotation_into_view(heading, target, math.pi / 2)
    torch.testing.assert_close(theta, torch.tensor([0.0, math.pi / 2, math.pi / 4, 0.0]))
