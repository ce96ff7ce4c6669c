"""The real-data model's pedestrian (anticipation) and group (formation) modules, by hand."""

from __future__ import annotations

import math

import torch

from sfmgnet.nn.interactions import AnticipatoryPedestrianModule, GroupFormationModule

DTYPE = torch.float64


def module(kernels=((1.5, 0.2, 2.0),), anisotropy=0.3) -> AnticipatoryPedestrianModule:
    return AnticipatoryPedestrianModule(kernels, anisotropy).to(DTYPE)


def slot(offset, relative_velocity, velocity):
    """One agent with one neighbour slot: (offset, relative velocity, valid, own velocity)."""
    t = lambda v: torch.tensor(v, dtype=DTYPE)  # noqa: E731
    return (t(offset)[None, None, None], t(relative_velocity)[None, None, None],
            torch.ones(1, 1, 1, dtype=torch.bool), t(velocity)[None, None])


def test_a_head_on_neighbour_pushes_sideways_with_the_kernel_strength():
    # α walks +x at 1 m/s, β comes the other way 0.3 m to α's left, 4 m ahead: they would be
    # closest in t* = 2 s at d* = 0.3 m, so α is pushed along s = (0, −0.3), to its right.
    force = module()(*slot((-4.0, -0.3), (2.0, 0.0), (1.0, 0.0)))[0, 0]
    closing = 8 / (math.sqrt(16.09) * 2)
    cos_phi = 4 / math.sqrt(16.09)  # β is ahead
    weight = 0.3 + 0.7 * (1 + cos_phi) / 2
    expected = closing * weight * 1.5 * math.exp(-0.3 / 0.2 - 2.0 / 2.0)
    torch.testing.assert_close(force, torch.tensor([0.0, -expected], dtype=DTYPE),
                               atol=1e-5, rtol=1e-4)


def test_a_neighbour_behind_counts_the_anisotropy_floor():
    ahead = module()(*slot((-4.0, -0.3), (2.0, 0.0), (1.0, 0.0)))[0, 0]
    # the same approach with β behind α (α walking away from it, β faster): cos φ < 0
    behind = module()(*slot((4.0, -0.3), (-2.0, 0.0), (1.0, 0.0)))[0, 0]
    ratio = behind.norm() / ahead.norm()
    cos_phi = 4 / math.sqrt(16.09)
    expected = (0.3 + 0.7 * (1 - cos_phi) / 2) / (0.3 + 0.7 * (1 + cos_phi) / 2)
    assert math.isclose(ratio.item(), expected, rel_tol=1e-6)


def test_receding_pairs_and_pairs_walking_together_exert_nothing():
    receding = module()(*slot((-1.0, -0.3), (-2.0, 0.0), (1.0, 0.0)))
    together = module()(*slot((0.0, -0.5), (0.0, 0.0), (1.2, 0.0)))
    assert not receding.any() and not together.any()


def test_an_empty_slot_exerts_nothing():
    offset, velocity, _, own = slot((-1.0, 0.0), (2.0, 0.0), (1.0, 0.0))
    assert not module()(offset, velocity, torch.zeros(1, 1, 1, dtype=torch.bool), own).any()


def test_the_force_falls_with_the_distance_and_the_time_of_the_closest_approach():
    net = module(((1.0, 0.2, 2.0), (0.5, 0.6, 1.0)))
    d = torch.tensor([0.0, 0.2, 0.5, 1.0], dtype=DTYPE)
    assert (net.magnitude(d, torch.ones_like(d)).diff() < 0).all()
    assert (net.magnitude(torch.zeros_like(d), d).diff() < 0).all()
    # Σ_j a_j exp(−d/b_j − t/T_j) at d = 0.2 m, t = 1 s
    expected = 1.0 * math.exp(-1.0 - 0.5) + 0.5 * math.exp(-0.2 / 0.6 - 1.0)
    assert math.isclose(net.magnitude(d[1:2], torch.ones(1, dtype=DTYPE)).item(), expected,
                        rel_tol=1e-6)


def formation(n: int = 3):
    net = GroupFormationModule((2.0, 3.0)).to(DTYPE)
    weights = torch.zeros(1, n, n, dtype=DTYPE)
    weights[0, :2, :2] = torch.tensor([[0.0, 1.0], [1.0, 0.0]], dtype=DTYPE)  # 0 and 1 a pair
    in_group = torch.tensor([[True, True] + [False] * (n - 2)])
    return net, weights, in_group


def test_a_group_walking_on_in_formation_feels_nothing():
    net, weights, in_group = formation()
    moved = torch.tensor([[[0.5, 0.1], [0.5, 0.1], [-1.0, 2.0]]], dtype=DTYPE)
    assert not net(weights, moved, moved * 0.3, in_group).any()


def test_a_member_follows_its_companion_and_the_companion_is_held_back():
    # member 1 moved 0.2 m to +y and turned to +y at 0.1 m/s more than it walked now:
    # member 0 is pulled k_p·0.2 + k_v·0.1 towards +y, member 1 as much back.
    net, weights, in_group = formation()
    displacement = torch.tensor([[[0.0, 0.0], [0.0, 0.2], [5.0, 5.0]]], dtype=DTYPE)
    velocity = torch.tensor([[[0.0, 0.0], [0.0, 0.1], [1.0, 1.0]]], dtype=DTYPE)
    force = net(weights, displacement, velocity, in_group)[0]
    expected = 2.0 * 0.2 + 3.0 * 0.1
    torch.testing.assert_close(force[0], torch.tensor([0.0, expected], dtype=DTYPE))
    torch.testing.assert_close(force[1], torch.tensor([0.0, -expected], dtype=DTYPE))
    assert not force[2].any()  # not in a group
