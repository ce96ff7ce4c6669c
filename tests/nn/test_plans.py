"""Conditioning on a robot's plan (sfmgnet.nn.rollout with plan / plan_mask), on the shipped
real-data model: the planned agent moves exactly along its plan, a plan through a walker's
path makes the walker give way (along the separation their closest approach would have), a
walker coming head-on passes a robot with room, a plan far away changes nothing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from sfmgnet.contract import ANNOTATION_STEP_S, HORIZON_STEPS, SIM_STEP_S
from sfmgnet.engine import ALL_MODULES_ON
from sfmgnet.nn.rollout import network_rollout
from sfmgnet.nn.weights import load_network
from sfmgnet.physics.closest_approach import closest_approach
from sfmgnet.physics.forces import Obstacles


@pytest.fixture(scope="module")
def net():
    return load_network(Path("models/sfmgnet.pt"))


def walker_window(start: tuple[float, float], velocity: tuple[float, float], n: int
                  ) -> np.ndarray:
    t = (np.arange(n) - (n - 1)) * SIM_STEP_S
    return np.asarray(start)[None] + t[:, None] * np.asarray(velocity)[None]


def predict(net, windows: list[np.ndarray], plans: dict[int, np.ndarray]
            ) -> tuple[np.ndarray, np.ndarray]:
    """(positions (A, 12, 2), forces (A, 12, 5, 2)) of one scene without obstacles."""
    a = len(windows)
    window = torch.as_tensor(np.stack(windows)[None])
    goal = window[:, :, -1] + 10.0 * torch.nn.functional.normalize(
        window[:, :, -1] - window[:, :, -2], dim=-1)
    plan = torch.zeros(1, a, HORIZON_STEPS, 2, dtype=torch.float64)
    plan_mask = torch.zeros(1, a, dtype=torch.bool)
    for i, path in plans.items():
        plan[0, i] = torch.as_tensor(path)
        plan_mask[0, i] = True
    empty = Obstacles(torch.zeros(1, 0, 2, 2, dtype=torch.float64), torch.zeros(1, 0, dtype=bool),
                      torch.zeros(1, 0, 3, dtype=torch.float64), torch.zeros(1, 0, dtype=bool))
    with torch.no_grad():
        result = network_rollout(net, window, torch.ones(1, a, dtype=torch.bool), goal,
                                 torch.full((1, a), -1), empty,
                                 torch.tensor(ALL_MODULES_ON, dtype=torch.float64),
                                 plan=plan, plan_mask=plan_mask)
    return result.positions[0].numpy(), result.forces[0].numpy()


def straight_plan(start: tuple[float, float], velocity: tuple[float, float]) -> np.ndarray:
    t = np.arange(1, HORIZON_STEPS + 1) * ANNOTATION_STEP_S
    return np.asarray(start)[None] + t[:, None] * np.asarray(velocity)[None]


def test_the_planned_agent_moves_exactly_along_its_plan(net):
    n = net.window_steps
    plan = straight_plan((3.0, 2.0), (0.0, -1.0)) + np.sin(np.arange(12))[:, None] * 0.1
    positions, _ = predict(net, [walker_window((0, 0), (1.3, 0), n),
                                 walker_window((3, 2), (0, 0), n)], {1: plan})
    np.testing.assert_allclose(positions[1], plan, atol=1e-12)


def test_a_plan_through_the_walkers_path_makes_the_walker_give_way(net):
    """The robot crosses 4 m ahead of the walker as the walker gets there. The walker's
    pedestrian force points along the separation the two would have at their closest approach
    (from where each is and goes at the start of the step), and the walker passes the robot
    wider than it would without reacting to it."""
    n = net.window_steps
    walker = walker_window((0, 0), (1.3, 0), n)
    robot_start, robot_velocity = (4.0, 3.0), (0.0, -1.0)
    crossing = straight_plan(robot_start, robot_velocity)
    alone, _ = predict(net, [walker], {})
    positions, forces = predict(net, [walker, walker_window(robot_start, robot_velocity, n)],
                                {1: crossing})
    assert np.abs(positions[0] - alone[0]).max() > 0.03  # the walker's path bends
    walker_then = np.vstack([walker[-1], positions[0, :-1]])
    walker_velocity = np.diff(np.vstack([walker[-1], positions[0]]), axis=0) / ANNOTATION_STEP_S
    robot_then = np.vstack([robot_start, crossing[:-1]])
    approach = closest_approach(torch.as_tensor(walker_then - robot_then),
                                torch.as_tensor(walker_velocity - np.asarray(robot_velocity)),
                                4.8)
    pedestrian = forces[0, :, 2]
    size = np.linalg.norm(pedestrian, axis=1)
    acting = size > 1e-3
    assert acting.sum() >= 2 and size.max() > 0.05
    cosine = (pedestrian[acting] * approach.direction.numpy()[acting]).sum(1) / size[acting]
    assert (cosine > 0.9).all(), cosine
    gap = np.linalg.norm(positions[0] - crossing, axis=1).min()
    assert gap > np.linalg.norm(alone[0] - crossing, axis=1).min()


def passing_distance(walker: np.ndarray, robot: np.ndarray, parts: int = 8) -> float:
    """Smallest distance between two paths (12, 2), straight between their points [m]."""
    f = np.linspace(0.0, 1.0, parts + 1)[:, None, None]
    a = walker[:-1][None] + f * np.diff(walker, axis=0)[None]
    b = robot[:-1][None] + f * np.diff(robot, axis=0)[None]
    return float(np.linalg.norm(a - b, axis=-1).min())


def test_a_walker_coming_head_on_passes_the_robot_with_room(net):
    """A person walks at 1.2 m/s straight at a robot that comes the other way at 1 m/s, 0.3 m
    off the person's line: without reacting they would pass at 0.3 m; with the robot's plan
    the person passes it at 0.5 m or more (steps aside or slows)."""
    n = net.window_steps
    walker = walker_window((0, 0), (1.2, 0), n)
    robot_start, robot_velocity = (6.0, 0.3), (-1.0, 0.0)
    plan = straight_plan(robot_start, robot_velocity)
    positions, _ = predict(net, [walker, walker_window(robot_start, robot_velocity, n)],
                           {1: plan})
    alone, _ = predict(net, [walker], {})
    path = np.vstack([walker[-1], positions[0]])
    robot_path = np.vstack([robot_start, plan])
    assert passing_distance(np.vstack([walker[-1], alone[0]]), robot_path) < 0.32
    assert passing_distance(path, robot_path) >= 0.5


@pytest.mark.parametrize(("start", "velocity"), [
    ((60.0, 60.0), (1.0, 0.0)),  # 85 m off, walking alongside
    ((60.0, 0.0), (-1.0, 0.0)),  # 60 m ahead on the walker's own line, coming at it
    ((0.0, 60.0), (0.0, -1.0)),  # 60 m to the side, walking toward its line
], ids=["alongside", "ahead-head-on", "side"])
def test_a_plan_far_away_changes_nothing(net, start, velocity):
    n = net.window_steps
    walker = walker_window((0, 0), (1.3, 0), n)
    alone, _ = predict(net, [walker], {})
    far, _ = predict(net, [walker, walker_window(start, velocity, n)],
                     {1: straight_plan(start, velocity)})
    np.testing.assert_allclose(far[0], alone[0], atol=1e-6)


def test_plot_plan_draws_a_real_scene_and_says_how_far_the_others_moved(data_root, tmp_path,
                                                                        capsys):
    from sfmgnet.cli import main

    out = tmp_path / "plan.png"
    assert main(["plot-plan", "--data-root", str(data_root), "--scene", "zara01",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert out.stat().st_size > 10_000
    assert "replaced by a robot" in printed and "predicted path moves by up to" in printed
