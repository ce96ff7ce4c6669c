"""The figure of ``sfmgnet plot-plan``: a recorded scene's predictions without and with a
robot's plan, side by side (matplotlib, imported when drawing)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sfmgnet.evaluate.plans import PlanEffect
from sfmgnet.evaluate.windows import WindowBatch


def plot_plan_effect(windows: WindowBatch, scene: int, effect: PlanEffect, title: str,
                     out: str | Path) -> Path:
    """Left: everyone predicted (the robot too, as the pedestrian it replaced). Right: the
    robot on its plan (red), the others' predictions under it (solid) over the unconditioned
    ones (dashed, faint)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(13, 6), sharex=True, sharey=True)
    real = np.flatnonzero(windows.agent_mask[scene])
    colours = plt.get_cmap("tab10")
    for ax, conditioned in zip(axes, (False, True), strict=True):
        for segment in windows.segments[scene][windows.segment_mask[scene]]:
            ax.plot(segment[:, 0], segment[:, 1], color="black", linewidth=2)
        for n, k in enumerate(real):
            past = windows.history[scene, k][windows.history_mask[scene, k]]
            ax.plot(past[:, 0], past[:, 1], "-", color="gray", linewidth=1.2)
            if k == effect.robot and conditioned:
                ax.plot(*np.vstack([past[-1:], effect.plan]).T, "-", color="red", linewidth=3,
                        label="robot's plan")
                continue
            colour = "red" if k == effect.robot else colours(n % 10)
            before = np.vstack([past[-1:], effect.unconditioned[k]])
            if conditioned:
                ax.plot(*before.T, "--", color=colour, linewidth=1, alpha=0.5)
                ax.plot(*np.vstack([past[-1:], effect.conditioned[k]]).T, "-", color=colour,
                        linewidth=1.8)
            else:
                ax.plot(*before.T, "-", color=colour, linewidth=1.8)
        ax.set_title("with the robot's plan: solid (dashed: without)" if conditioned else
                     "unconditioned: the robot predicted as the pedestrian it replaces",
                     fontsize=9)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[1].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
