"""SFMGNet (full and goal-only) with each goal source on the real scenes.

Run: .venv/bin/python experiments/goal_source.py [--model models/sfmgnet.pt]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from sfmgnet.contract import GOAL_SOURCES
from sfmgnet.data import load_scene
from sfmgnet.evaluate.harness import evaluate, format_table
from sfmgnet.evaluate.network_predictor import SFMGNetPredictor
from sfmgnet.evaluate.sfmg_baseline import baseline_predictors
from sfmgnet.evaluate.windows import scene_windows
from sfmgnet.nn.weights import load_network


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    parser.add_argument("--scenes", default="eth,zara01,univ")
    args = parser.parse_args()
    net = load_network(args.model)
    root = Path(os.environ.get("SFMGNET_DATA", "../shared/datasets/opentraj"))
    scenes = {name: scene_windows(load_scene(root, name)) for name in args.scenes.split(",")}
    predictors = [baseline_predictors()["cv"], baseline_predictors()["cv3"]]
    for source in GOAL_SOURCES:
        for ablation in ("att", "full"):
            predictors.append(SFMGNetPredictor(net, f"{ablation}-{source}", ablation,
                                               goal_source=source))
    print(format_table(evaluate(scenes, predictors)))


if __name__ == "__main__":
    main()
