"""The component layout of the per-pair physics: the same lengths as the (…, 2) layout, and
finite gradients where vectors vanish (padded pairs, an agent on a wall), which training needs."""

from __future__ import annotations

import pytest
import torch

from sfmgnet.physics.closest_approach import closest_approach
from sfmgnet.physics.geometry import nearest_prepared_obstacle, prepare_obstacles
from sfmgnet.physics.planar import PlanarVector


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_lengths_are_those_of_the_vectors(dtype):
    vectors = torch.randn(1000, 2, dtype=dtype, generator=torch.Generator().manual_seed(0))
    vectors[::7] *= 1e-6
    torch.testing.assert_close(PlanarVector.of(vectors).norm(),
                               torch.linalg.vector_norm(vectors, dim=-1))
    torch.testing.assert_close(PlanarVector.of(vectors).stacked(), vectors, rtol=0, atol=0)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_zero_vector_has_length_near_zero_and_a_finite_gradient(dtype):
    x = torch.zeros(3, dtype=dtype, requires_grad=True)
    y = torch.zeros(3, dtype=dtype, requires_grad=True)
    length = PlanarVector(x, y).norm()
    assert (length < 1e-18).all()
    length.sum().backward()
    assert torch.isfinite(x.grad).all() and torch.isfinite(y.grad).all()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_closest_approach_of_coincident_pairs_at_rest_has_finite_gradients(dtype):
    # A pair on top of each other, a pair at rest relative to each other, and an ordinary one.
    offset = torch.tensor([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]], dtype=dtype, requires_grad=True)
    relative = torch.tensor([[0.0, 0.0], [0.0, 0.0], [-1.0, 0.0]], dtype=dtype,
                            requires_grad=True)
    approach = closest_approach(offset, relative, 4.8)
    total = (approach.distance_m.sum() + approach.direction.sum() + approach.closing.sum()
             + approach.time_s.sum())
    total.backward()
    assert torch.isfinite(offset.grad).all() and torch.isfinite(relative.grad).all()
    assert approach.closing[2] > 0 and approach.closing[:2].abs().max() == 0


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_an_agent_standing_on_a_wall_has_finite_gradients(dtype):
    segments = torch.tensor([[[[0.0, 0.0], [4.0, 0.0]]]], dtype=dtype)  # (S, M, 2, 2)
    circles = torch.tensor([[[2.0, 3.0, 0.5]]], dtype=dtype)  # (S, C, 3)
    obstacles = prepare_obstacles(segments, torch.ones(1, 1, dtype=torch.bool), circles,
                                  torch.ones(1, 1, dtype=torch.bool))
    pos = torch.tensor([[[1.0, 0.0], [2.0, 2.5], [3.0, -1.0]]], dtype=dtype,
                       requires_grad=True)  # on the wall, on the circle's rim, beside the wall
    nearest = nearest_prepared_obstacle(pos, obstacles)
    (nearest.distance.sum() + nearest.direction.sum() + nearest.point.sum()).backward()
    assert torch.isfinite(pos.grad).all()
    torch.testing.assert_close(nearest.distance, torch.tensor([[0.0, 0.0, 1.0]], dtype=dtype),
                               rtol=0, atol=1e-12)
