"""The interpretability check on both shipped models, the real-data default and the paper's
synthetic-trained one: on canonical scenes each force points the physically right way (beside
the analytic SFMG force on the same state, or, for the real-data model's anticipating forces,
beside the closest approach they read), and the forces of absent things are exactly zero.
The synthetic model's strengths are the simulator's, so they are checked against it too; the
real-data model's are calibrated on real walkers, so only their directions are."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from sfmgnet.evaluate.canonical import CANONICAL_SCENES, canonical_forces, cosine
from sfmgnet.nn.rollout import network_rollout
from sfmgnet.nn.weights import load_network
from sfmgnet.physics.closest_approach import closest_approach
from sfmgnet.physics.forces import Obstacles
from sfmgnet.tracks import grid_windows

GOAL, OBSTACLE, PEDESTRIAN, GROUP, TOTAL = range(5)
SCENES = {scene.title: scene for scene in CANONICAL_SCENES}


SYNTHETIC, REAL = Path("models/sfmgnet-synthetic.pt"), Path("models/sfmgnet.pt")


@pytest.fixture(scope="module", params=[SYNTHETIC, REAL], ids=["synthetic", "real"])
def net(request):
    return load_network(request.param)


def simulator_strength(net) -> bool:
    """Whether the model's strengths are the simulator's (checked against it)."""
    return net.architecture == "synthetic"


def test_the_real_models_forces_add_up_to_its_total():
    model = load_network(REAL)
    for scene in CANONICAL_SCENES:
        network, _ = canonical_forces(model, scene)
        torch.testing.assert_close(network[:, :4].sum(dim=1), network[:, TOTAL], atol=1e-12,
                                   rtol=0)


def test_lone_walker_feels_only_its_goal(net):
    network, _ = canonical_forces(net, SCENES["lone walker"])
    assert torch.all(network[0, [OBSTACLE, PEDESTRIAN, GROUP]] == 0)
    goal = network[0, GOAL]
    # Along the walk, never sideways; the synthetic model's towards the goal (+x) or nothing
    # (the real-data model may have learned that walkers slow down: v⁰ below |v|).
    assert abs(goal[1]) < 0.1, goal
    if simulator_strength(net):
        assert goal[0] > -0.05, goal


def test_wall_pushes_away_with_about_the_analytic_strength(net):
    """The synthetic model pushes a walker away from a wall it walks along, as the simulator
    does; the real-data model only one who heads for the wall (people walk along walls at
    the distance they chose)."""
    along, analytic = canonical_forces(net, SCENES["walker 0.5 m below a wall"])
    towards, analytic_towards = canonical_forces(
        net, SCENES["walker heading at 45° for a wall 0.5 m away"])
    if simulator_strength(net):
        assert cosine(along[0, OBSTACLE], analytic[0, OBSTACLE]) > 0.99
        ratio = torch.linalg.vector_norm(along[0, OBSTACLE]) / torch.linalg.vector_norm(
            analytic[0, OBSTACLE])
        assert 0.75 < ratio < 1.25, ratio
        assert along[0, TOTAL, 1] < 0  # the total moves it away from the wall
    else:
        assert torch.all(along[0, OBSTACLE] == 0)
    assert cosine(towards[0, OBSTACLE], analytic_towards[0, OBSTACLE]) > 0.99
    for network in (along, towards):
        assert torch.all(network[0, [PEDESTRIAN, GROUP]] == 0)


def test_head_on_pair_repel_each_other_symmetrically(net):
    """The synthetic model repels along the line between the two (Eq. 4); the real-data
    model along the separation they would have at their closest approach, sideways."""
    scene = SCENES["head-on pair 1 m apart"]
    network, analytic = canonical_forces(net, scene)
    start, velocity = torch.tensor(scene.start), torch.tensor(scene.velocity)
    for agent, other in ((0, 1), (1, 0)):
        if simulator_strength(net):
            expected = analytic[agent, PEDESTRIAN]
            ratio = torch.linalg.vector_norm(network[agent, PEDESTRIAN]) / (
                torch.linalg.vector_norm(expected))
            assert 0.5 < ratio < 2.0, ratio
        else:
            expected = closest_approach(start[agent] - start[other],
                                        velocity[agent] - velocity[other], 4.8).direction
            assert torch.linalg.vector_norm(network[agent, PEDESTRIAN]) > 1e-3
        assert cosine(network[agent, PEDESTRIAN], expected.to(network.dtype)) > 0.95
    torch.testing.assert_close(network[0, PEDESTRIAN], -network[1, PEDESTRIAN], atol=1e-3,
                               rtol=0)
    assert torch.all(network[:, [OBSTACLE, GROUP]] == 0)


def switched_off(net, force: int) -> bool:
    """Whether validation switched ``force`` off in the real-data model's weights."""
    enabled = getattr(net, "force_enabled", None)
    return enabled is not None and float(enabled[force]) == 0.0


def test_group_leader_is_held_back_and_the_follower_is_not(net):
    """The synthetic model's gaze force holds back a leader whose follower is out of view;
    the real-data model's group keeps the formation it walks in, so a group walking on as it
    walks now feels nothing (its formation force at work: tests/nn/test_interactions.py)."""
    network, analytic = canonical_forces(net, SCENES["group of two, leader 0.8 m ahead"])
    if switched_off(net, GROUP) or not simulator_strength(net):
        assert torch.all(network[:, GROUP] == 0)
        return
    leader, follower = network[0, GROUP], network[1, GROUP]
    assert cosine(leader, analytic[0, GROUP]) > 0.95  # gaze: −S_vis θ V_desired, backwards
    if simulator_strength(net):
        assert torch.linalg.vector_norm(leader) > 0.25 * torch.linalg.vector_norm(
            analytic[0, GROUP])
    assert torch.linalg.vector_norm(follower) < 0.1 * torch.linalg.vector_norm(leader)
    assert torch.all(network[:, OBSTACLE] == 0)


def test_a_standing_person_stays_put():
    """Someone standing, annotated with 3 cm of jitter: after 4.8 s the real-data model has
    moved 90% of them less than 25 cm (6 cm median today), under a fifth of what constant
    velocity does (it sends them off along the last jitter, 58 cm median)."""
    model = load_network(REAL)
    rng = np.random.default_rng(0)
    n = 200
    history = rng.normal(0.0, 0.03, (n, 1, 8, 2)) + np.array([3.0, 4.0])
    window = torch.from_numpy(grid_windows(history, np.ones((n, 1, 8), bool), 0.4,
                                           model.window_steps))
    goal = window[:, :, -1] + torch.tensor([10.0, 0.0], dtype=torch.float64)
    with torch.no_grad():
        result = network_rollout(model, window, torch.ones(n, 1, dtype=torch.bool), goal,
                                 torch.full((n, 1), -1), Obstacles.empty(n, torch.float64),
                                 torch.ones(4, dtype=torch.float64))
    drift = np.linalg.norm(result.positions[:, 0, -1].numpy() - history[:, 0, -1], axis=-1)
    cv_drift = 12 * np.linalg.norm(history[:, 0, -1] - history[:, 0, -2], axis=-1)
    assert np.percentile(drift, 90) < 0.25, np.percentile(drift, 90)
    assert np.median(drift) < 0.2 * np.median(cv_drift)
