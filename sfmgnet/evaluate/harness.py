"""Run predictors over scenes and gather the protocol's numbers in the JSON shape of
``sfmgnet evaluate``."""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sfmgnet.contract import ANNOTATION_STEP_S
from sfmgnet.evaluate.metrics import (
    displacement_errors,
    near_collision_rate,
    trajnet_collision_rates,
)
from sfmgnet.evaluate.predictors import Predictor
from sfmgnet.evaluate.windows import HORIZON_STEPS, OBSERVED_STEPS, WindowBatch

logger = logging.getLogger(__name__)


def check_prediction_shape(name: str, positions: np.ndarray, windows: WindowBatch) -> None:
    expected = (windows.n_scenes, windows.agent_mask.shape[1], HORIZON_STEPS, 2)
    if positions.shape != expected:
        raise ValueError(f"predictor {name!r} returned positions of shape {positions.shape}, "
                         f"expected {expected}")


def evaluate_windows(windows: WindowBatch, predictor: Predictor) -> dict[str, Any]:
    """ADE, FDE, window count and near-collision rate of one predictor on one scene."""
    started = time.perf_counter()
    prediction = predictor.predict(windows)
    check_prediction_shape(predictor.name, prediction.positions, windows)
    ade, fde = displacement_errors(prediction.positions, windows.future, windows.target_mask)
    valid = np.broadcast_to(windows.agent_mask[:, :, None], prediction.positions.shape[:3])
    result = {
        "ade": float(ade.mean()) if len(ade) else float("nan"),
        "fde": float(fde.mean()) if len(fde) else float("nan"),
        "windows": len(ade),
        "collision_rate": near_collision_rate(prediction.positions, valid, windows.target_mask),
        **{k: v for k, v in trajnet_collision_rates(
            prediction.positions, windows.future, windows.future_mask, windows.agent_mask,
            windows.target_mask).items() if k != "targets"},
    }
    logger.info("%s on %s: %d windows in %.2f s", predictor.name, windows.scene,
                len(ade), time.perf_counter() - started)
    return result


def evaluate(scenes: Mapping[str, WindowBatch], predictors: Sequence[Predictor]
             ) -> dict[str, Any]:
    """Every predictor on every scene.

    Returns:
        ``{"protocol": {...}, "scenes": {scene: {predictor: {ade, fde, windows,
        collision_rate}}}, "average": {predictor: {ade, fde}}, "ground_truth": {scene:
        {collision_rate, windows}}}``; the average is the mean over the listed scenes.
    """
    results: dict[str, Any] = {
        "protocol": {"obs": OBSERVED_STEPS, "pred": HORIZON_STEPS, "step_s": ANNOTATION_STEP_S},
        "scenes": {},
        "average": {},
        "ground_truth": {},
    }
    for scene, windows in scenes.items():
        results["scenes"][scene] = {p.name: evaluate_windows(windows, p) for p in predictors}
        results["ground_truth"][scene] = {
            "collision_rate": near_collision_rate(windows.future, windows.future_mask,
                                                  windows.target_mask),
            "windows": windows.n_windows,
        }
    for predictor in predictors:
        rows = [results["scenes"][s][predictor.name] for s in scenes]
        if rows:
            results["average"][predictor.name] = {
                "ade": float(np.mean([r["ade"] for r in rows])),
                "fde": float(np.mean([r["fde"] for r in rows])),
            }
    return results


def format_table(results: Mapping[str, Any], digits: int = 3) -> str:
    """The results as a Markdown table: rows scenes and their average, cells ``ADE/FDE`` [m];
    a cell of a scene the predictor's model was trained on (``results["seen_in_training"]``)
    is marked ``*``."""
    names = list(results["average"])
    seen = results.get("seen_in_training", {})
    lines = ["| scene | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]

    def cell(entry: Mapping[str, float]) -> str:
        return f"{entry['ade']:.{digits}f}/{entry['fde']:.{digits}f}"

    for scene, row in results["scenes"].items():
        lines.append(f"| {scene} | " + " | ".join(
            cell(row[n]) + ("*" if scene in seen.get(n, ()) else "") for n in names) + " |")
    lines.append("| average | " + " | ".join(cell(results["average"][n]) for n in names) + " |")
    return "\n".join(lines)


def format_collision_table(results: Mapping[str, Any]) -> str:
    """Near-collision rates [% of future steps] per scene, ground truth beside the predictors."""
    names = list(results["average"])
    lines = ["| scene | windows | ground truth | " + " | ".join(names) + " |",
             "|---" * (len(names) + 3) + "|"]
    for scene, row in results["scenes"].items():
        truth = results["ground_truth"][scene]
        lines.append(f"| {scene} | {truth['windows']} | {100 * truth['collision_rate']:.2f} | "
                     + " | ".join(f"{100 * row[n]['collision_rate']:.2f}" for n in names) + " |")
    return "\n".join(lines)


def format_trajnet_collision_table(results: Mapping[str, Any]) -> str:
    """Trajnet++'s Col-I / Col-II [% of targets] per scene and predictor."""
    names = list(results["average"])
    lines = ["| scene | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for scene, row in results["scenes"].items():
        lines.append(f"| {scene} | " + " | ".join(
            f"{row[n]['col1']:.2f} / {row[n]['col2']:.2f}" for n in names) + " |")
    return "\n".join(lines)
