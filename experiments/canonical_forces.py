"""Print SFMGNet's five accelerations on the canonical scenes beside the analytic SFMG forces
on the same state (the interpretability check; tests/evaluate/test_canonical.py asserts it).

Run: .venv/bin/python experiments/canonical_forces.py [--model models/sfmgnet-synthetic.pt]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sfmgnet.contract import PREDICTED_FORCES
from sfmgnet.evaluate.canonical import CANONICAL_SCENES, canonical_forces
from sfmgnet.nn.weights import load_network


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=Path("models/sfmgnet-synthetic.pt"))
    net = load_network(parser.parse_args().model)
    print("| scene | agent | force | SFMGNet [m/s²] | analytic SFMG [m/s²] |")
    print("|---|---|---|---|---|")
    for scene in CANONICAL_SCENES:
        network, analytic = canonical_forces(net, scene)
        for agent in range(network.shape[0]):
            for k, name in enumerate(PREDICTED_FORCES):
                n, a = network[agent, k].tolist(), analytic[agent, k].tolist()
                print(f"| {scene.title} | {agent} | {name} | ({n[0]:+.2f}, {n[1]:+.2f}) | "
                      f"({a[0]:+.2f}, {a[1]:+.2f}) |")


if __name__ == "__main__":
    main()
