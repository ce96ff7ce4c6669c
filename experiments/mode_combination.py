"""How modes of different people combine in one rollout, measured (issue 18): (a) joint, as
shipped: mode m rolls everyone out toward their own m-th mode, M copies of a scene; (b) each
person alone: a target's mode m with everyone else at their single future, M copies per
target. Same model, candidates and calibration; minADE_M / minFDE_M over the same targets.

Run: .venv/bin/python experiments/mode_combination.py --scenes eth,zara01 [--modes 5]
     [--model runs/loso/<scene>/sfmgnet.pt per scene: --loso]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from sfmgnet.data import load_scene, resolve_data_root
from sfmgnet.evaluate.metrics import mode_displacement_errors
from sfmgnet.evaluate.modes import NetworkModes, load_mode_calibration, modes_path_for
from sfmgnet.evaluate.registry import network_predictors
from sfmgnet.evaluate.windows import scene_windows
from sfmgnet.goals.modes import goal_modes


def min_errors(positions: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """positions (N, M, 12, 2), truth (N, 12, 2) → (minADE, minFDE)."""
    ade, fde = mode_displacement_errors(positions, truth)
    return float(ade.min(1).mean()), float(fde.min(1).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", default="eth,zara01")
    parser.add_argument("--modes", type=int, default=5)
    parser.add_argument("--loso", action="store_true",
                        help="each scene with its leave-one-out fold model (runs/loso/<scene>)")
    args = parser.parse_args()
    root = resolve_data_root(None)
    for scene in args.scenes.split(","):
        model = Path(f"runs/loso/{scene}/sfmgnet.pt") if args.loso else Path("models/sfmgnet.pt")
        predictor = network_predictors(model)["sfmgnet"]
        modes = NetworkModes(predictor, load_mode_calibration(modes_path_for(model)))
        windows = scene_windows(load_scene(root, scene))
        inputs, candidates = modes.candidates(windows)
        chosen = goal_modes(candidates, args.modes, modes.calibration)
        shape = windows.agent_mask.shape
        goals = chosen.goal_points.reshape(*shape, args.modes, 2)
        scenes, rows = np.nonzero(windows.target_mask)
        truth = windows.future[scenes, rows]
        started = time.perf_counter()
        joint = modes.rollouts(inputs, chosen.goal_points)[scenes, rows]
        joint_s = time.perf_counter() - started
        # (b): one copy of its scene per target, only the target's goal changed.
        copies = {k: (v if k == "module_mask" else v[scenes]) for k, v in inputs.items()}
        alone = []
        started = time.perf_counter()
        for m in range(args.modes):
            goal = copies["goal"].copy()
            goal[np.arange(len(scenes)), rows] = goals[scenes, rows, m]
            positions = predictor.run_inputs({**copies, "goal": goal}).positions
            alone.append(positions[np.arange(len(scenes)), rows])
        alone_s = time.perf_counter() - started
        a = min_errors(joint, truth)
        b = min_errors(np.stack(alone, axis=1), truth)
        print(f"{scene} ({len(scenes)} targets, {model}): joint minADE/minFDE "
              f"{a[0]:.4f}/{a[1]:.4f} in {joint_s:.1f} s ({windows.n_scenes} scenes x "
              f"{args.modes}); each alone {b[0]:.4f}/{b[1]:.4f} in {alone_s:.1f} s "
              f"({len(scenes)} scenes x {args.modes})")


if __name__ == "__main__":
    main()
