"""The interpretability check on the shipped model: on canonical scenes each of SFMGNet's
forces points the physically right way (beside the analytic SFMG force on the same state),
and the forces of absent things are exactly zero."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from sfmgnet.evaluate.canonical import CANONICAL_SCENES, canonical_forces, cosine
from sfmgnet.evaluate.network_predictor import load_network

GOAL, OBSTACLE, PEDESTRIAN, GROUP, TOTAL = range(5)
SCENES = {scene.title: scene for scene in CANONICAL_SCENES}


@pytest.fixture(scope="module")
def net():
    return load_network(Path("models/sfmgnet.pt"))


def test_lone_walker_feels_only_its_goal(net):
    network, _ = canonical_forces(net, SCENES["lone walker"])
    assert torch.all(network[0, [OBSTACLE, PEDESTRIAN, GROUP]] == 0)
    goal = network[0, GOAL]
    # Towards the goal (+x) or nothing: never away from it or sideways.
    assert goal[0] > -0.05 and abs(goal[1]) < 0.1, goal


def test_wall_pushes_away_with_about_the_analytic_strength(net):
    network, analytic = canonical_forces(net, SCENES["walker 0.5 m below a wall"])
    assert cosine(network[0, OBSTACLE], analytic[0, OBSTACLE]) > 0.99
    ratio = torch.linalg.vector_norm(network[0, OBSTACLE]) / torch.linalg.vector_norm(
        analytic[0, OBSTACLE])
    assert 0.75 < ratio < 1.25, ratio
    assert torch.all(network[0, [PEDESTRIAN, GROUP]] == 0)
    assert network[0, TOTAL, 1] < 0  # the total moves it away from the wall


def test_head_on_pair_repel_each_other_symmetrically(net):
    network, analytic = canonical_forces(net, SCENES["head-on pair 1 m apart"])
    for agent in (0, 1):
        assert cosine(network[agent, PEDESTRIAN], analytic[agent, PEDESTRIAN]) > 0.95
        ratio = torch.linalg.vector_norm(network[agent, PEDESTRIAN]) / torch.linalg.vector_norm(
            analytic[agent, PEDESTRIAN])
        assert 0.5 < ratio < 2.0, ratio
    torch.testing.assert_close(network[0, PEDESTRIAN], -network[1, PEDESTRIAN], atol=1e-3,
                               rtol=0)
    assert torch.all(network[:, [OBSTACLE, GROUP]] == 0)


def test_group_leader_is_held_back_and_the_follower_is_not(net):
    network, analytic = canonical_forces(net, SCENES["group of two, leader 0.8 m ahead"])
    leader, follower = network[0, GROUP], network[1, GROUP]
    assert cosine(leader, analytic[0, GROUP]) > 0.95  # gaze: −S_vis θ V_desired, backwards
    assert torch.linalg.vector_norm(leader) > 0.25 * torch.linalg.vector_norm(analytic[0, GROUP])
    assert torch.linalg.vector_norm(follower) < 0.1 * torch.linalg.vector_norm(leader)
    assert torch.all(network[:, OBSTACLE] == 0)
