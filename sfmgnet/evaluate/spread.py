"""Scores of a prediction's stated spread (each position's covariance, sfmgnet.uncertainty)
as a forecast:

- NLL: −log N(truth; predicted position, Σ) per position [nats, density per m²], the mean over
  the targets and the 12 steps (and at steps 4, 8 and 12);
- coverage: the share of truths inside the ellipse that holds probability p of the Gaussian
  (Mahalanobis radius² −2 ln(1 − p)), at steps 4, 8 and 12, for p = 50 % and 90 % (the
  targets) and p = 10 … 90 % (the reliability curve of ``sfmgnet plot-calibration``).

A calibrated spread covers p of the truths at every p.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

import numpy as np

from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.uncertainty import ellipse_radius_sq, gaussian_log_density, mahalanobis_sq

#: Horizon steps (1-based) whose coverage is reported: 1.6 s, 3.2 s and 4.8 s ahead.
COVERAGE_STEPS: Final = (4, 8, 12)
#: The nominal levels of the targets.
TARGET_LEVELS: Final = (0.5, 0.9)
#: The nominal levels of the reliability curve.
RELIABILITY_LEVELS: Final = tuple(round(0.1 * k, 1) for k in range(1, 10))


def spread_scores(positions: np.ndarray, covariance: np.ndarray, windows: WindowBatch
                  ) -> dict[str, Any]:
    """NLL and coverage of one predictor's (S, A, 12, 2) positions and (S, A, 12, 3)
    covariances over the targets of ``windows``."""
    target = windows.target_mask
    residual = windows.future[target] - positions[target]  # (N, 12, 2)
    sigma = covariance[target]
    nll = -gaussian_log_density(residual, sigma)  # (N, 12)
    distance_sq = mahalanobis_sq(residual, sigma)
    columns = [k - 1 for k in COVERAGE_STEPS]

    def coverage(level: float) -> list[float]:
        inside = distance_sq[:, columns] <= ellipse_radius_sq(level)
        return inside.mean(axis=0).tolist() if len(inside) else [float("nan")] * len(columns)

    empty = not len(nll)
    return {
        "nll": float("nan") if empty else float(nll.mean()),
        "nll_by_step": [float("nan") if empty else float(nll[:, k].mean()) for k in columns],
        "coverage": {f"{level:g}": coverage(level) for level in TARGET_LEVELS},
        "reliability": {f"{level:g}": coverage(level) for level in RELIABILITY_LEVELS},
        "steps": list(COVERAGE_STEPS),
    }


def format_spread_table(results: Mapping[str, Any]) -> str:
    """Per scene and predictor with a spread: NLL [nats per position] and the coverage of the
    50 % and 90 % ellipses at steps 4/8/12 [%], Markdown."""
    names = [n for n in results["average"]
             if any("spread" in row.get(n, {}) for row in results["scenes"].values())]
    if not names:
        return ""
    steps = "/".join(str(k) for k in COVERAGE_STEPS)
    lines = [f"NLL [nats per position] and coverage of the 50 % / 90 % ellipses at steps "
             f"{steps} [%]",
             "| scene | " + " | ".join(f"{n} NLL | {n} 50 % | {n} 90 %" for n in names) + " |",
             "|---" * (3 * len(names) + 1) + "|"]
    for scene, row in results["scenes"].items():
        cells = []
        for n in names:
            spread = row.get(n, {}).get("spread")
            if spread is None:
                cells.append(" | | ")
                continue
            cover = spread["coverage"]
            cells.append(f"{spread['nll']:.3f} | "
                         + " | ".join("/".join(f"{100 * c:.0f}" for c in cover[f"{lv:g}"])
                                      for lv in TARGET_LEVELS))
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
