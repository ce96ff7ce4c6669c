"""What each real scene's second differences say about its annotation noise, and how the
noise-adaptive estimate's constant-velocity forecast scores with a fixed noise ratio λ (every
force off): the table behind round 5 in docs/experiments.md.

Run: .venv/bin/python experiments/noise_ratio.py [--scenes eth,zara01,univ]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import torch

from sfmgnet.contract import ANNOTATION_STEP_S, HORIZON_STEPS
from sfmgnet.data import load_scene
from sfmgnet.evaluate.metrics import displacement_errors
from sfmgnet.evaluate.windows import scene_windows
from sfmgnet.nn.kinematics import (
    kalman_estimate,
    measured_noise_ratio,
    second_difference_correlation,
)

FIXED_RATIOS = (0.0, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", default="eth,zara01,univ")
    args = parser.parse_args()
    root = Path(os.environ.get("SFMGNET_DATA", "../shared/datasets/opentraj"))
    print("| scene | pooled ρ | moment estimate λ̂ | ADE at fixed λ " +
          " | ".join(f"{r:g}" for r in FIXED_RATIOS) + " |")
    for name in args.scenes.split(","):
        windows = scene_windows(load_scene(root, name))
        # The observed annotations (the 0.4 s grid) of every fully observed agent; the
        # others zero, which adds nothing to the pooled sums. All entries pooled as one.
        full = windows.history_mask.all(axis=2) & windows.agent_mask
        track = torch.from_numpy(np.where(full[..., None, None], windows.history, 0.0))
        rho = second_difference_correlation(track.reshape(1, -1, *track.shape[2:]))
        ade = []
        for ratio in FIXED_RATIOS:
            position, step = kalman_estimate(track, torch.full((track.shape[0],), ratio,
                                                               dtype=track.dtype))
            ahead = torch.arange(1, HORIZON_STEPS + 1, dtype=track.dtype)[None, None, :, None]
            predicted = (position[:, :, None] + ahead * step[:, :, None]).numpy()
            errors, _ = displacement_errors(predicted, windows.future, windows.target_mask)
            ade.append(float(errors.mean()))
        print(f"| {name} | {float(rho):+.2f} | {float(measured_noise_ratio(rho)):.2f} | " +
              " | ".join(f"{a:.3f}" for a in ade) + " |")
    print(f"(λ: position noise over velocity change per {ANNOTATION_STEP_S} s step)")


if __name__ == "__main__":
    main()
