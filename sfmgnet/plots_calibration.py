"""The reliability figure of stated spreads: predicted against observed coverage of each
nominal ellipse, one panel per reported horizon step, one line per scene and predictor (from
the JSON of ``sfmgnet evaluate``). matplotlib (the ``plot`` extra) is imported here only."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any


def plot_reliability(results: Mapping[str, Mapping[str, Any]], out: Path) -> Path:
    """Draw ``results`` ({label: spread scores of sfmgnet.evaluate.spread}) to ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not results:
        raise ValueError("nothing to draw: no predictor with a spread in the results")
    steps = next(iter(results.values()))["steps"]
    fig, axes = plt.subplots(1, len(steps), figsize=(4.2 * len(steps), 4.4), sharey=True)
    for column, (ax, step) in enumerate(zip(axes, steps, strict=True)):
        ax.plot([0, 1], [0, 1], color="gray", linewidth=1, linestyle="--", label="calibrated")
        ax.fill_between([0, 1], [-0.05, 0.95], [0.05, 1.05], color="gray", alpha=0.15,
                        label="±5 points")
        for label, scores in results.items():
            levels = [float(level) for level in scores["reliability"]]
            observed = [values[column] for values in scores["reliability"].values()]
            ax.plot(levels, observed, marker="o", markersize=3, label=label)
        ax.set_title(f"step {step} ({0.4 * step:.1f} s ahead)")
        ax.set_xlabel("nominal probability of the ellipse")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
    axes[0].set_ylabel("share of truths inside")
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
