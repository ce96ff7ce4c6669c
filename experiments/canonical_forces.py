"""Print SFMGNet's five accelerations on canonical scenes (the interpretability check of
issue 5): a lone walker, a walker by a wall, a head-on pair, a group with a member behind.

Run: .venv/bin/python experiments/canonical_forces.py [--model models/sfmgnet.pt]
Rows: goal, obstacle, pedestrian, group, total [m/s²], one block per agent.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch

from sfmgnet.evaluate.network_predictor import load_network
from sfmgnet.nn.features import WINDOW_STEPS, agent_features
from sfmgnet.nn.modules import ABLATIONS
from sfmgnet.physics.forces import Obstacles


def straight_window(start: list[list[float]], velocity: list[list[float]]) -> torch.Tensor:
    t = torch.arange(WINDOW_STEPS)[None, :, None] * 0.1
    return (torch.tensor(start)[:, None, :] + t * torch.tensor(velocity)[:, None, :])[None]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    net = load_network(parser.parse_args().model)
    wall = Obstacles(torch.tensor([[[[-10.0, 0.5], [10.0, 0.5]]]]),
                     torch.ones(1, 1, dtype=torch.bool), torch.zeros(1, 0, 3),
                     torch.zeros(1, 0, dtype=torch.bool))
    scenes = {
        "lone walker at 0.6 m/s, goal +x (expect goal +x, nothing else)":
            ([[0.0, 0.0]], [[0.6, 0.0]], [[10.0, 0.0]], [-1], Obstacles.empty(1)),
        "walker 0.5 m below a wall, goal +x (expect obstacle -y)":
            ([[0.0, 0.0]], [[1.2, 0.0]], [[10.0, 0.0]], [-1], wall),
        "head-on pair 2 m apart (expect pedestrian -x on the first, +x on the second)":
            ([[-1.0, 0.05], [1.0, -0.05]], [[1.2, 0.0], [-1.2, 0.0]],
             [[10.0, 0.0], [-10.0, 0.0]], [-1, -1], Obstacles.empty(1)),
        "group of two, second 3 m behind (expect group -x on the first, +x on the second)":
            ([[0.0, 0.0], [-3.0, 0.0]], [[1.2, 0.0], [1.2, 0.0]], [[10.0, 0.0], [10.0, 0.0]],
             [0, 0], Obstacles.empty(1)),
    }
    for title, (start, velocity, goal, group, obstacles) in scenes.items():
        window = straight_window(start, velocity)
        features = agent_features(window, torch.ones(1, len(start), dtype=torch.bool),
                                  torch.tensor([goal]), torch.tensor([group]), obstacles,
                                  math.pi / 2)
        with torch.no_grad():
            forces = net(features, torch.tensor(ABLATIONS["full"]))[0]
        print(title)
        for agent, rows in enumerate(forces):
            cells = ", ".join(f"{name} ({x:+.2f}, {y:+.2f})" for name, (x, y) in zip(
                ("goal", "obstacle", "pedestrian", "group", "total"), rows.tolist(),
                strict=True))
            print(f"  agent {agent}: {cells}")


if __name__ == "__main__":
    main()
