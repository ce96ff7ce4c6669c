"""Run predictors over scenes and gather the protocol's numbers in the JSON shape of
``sfmgnet evaluate``."""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sfmgnet.contract import ANNOTATION_STEP_S
from sfmgnet.evaluate.metrics import (
    SPEED_BANDS,
    displacement_errors,
    near_collision_rate,
    observed_mean_speed,
    trajnet_collision_rates,
)
from sfmgnet.evaluate.predictors import Predictor
from sfmgnet.evaluate.spread import spread_scores
from sfmgnet.evaluate.windows import HORIZON_STEPS, OBSERVED_STEPS, WindowBatch

logger = logging.getLogger(__name__)


def check_prediction_shape(name: str, positions: np.ndarray, windows: WindowBatch) -> None:
    expected = (windows.n_scenes, windows.agent_mask.shape[1], HORIZON_STEPS, 2)
    if positions.shape != expected:
        raise ValueError(f"predictor {name!r} returned positions of shape {positions.shape}, "
                         f"expected {expected}")


@dataclass(frozen=True)
class TargetErrors:
    """One predictor's errors on one scene, window by window (in (entry, agent) order), for
    intervals: ``entry`` (N,) the scene entry (start frame) of each window; ``ade``, ``fde``
    (N,) [m]; ``positions`` (S, A, 12, 2) the whole prediction [m]; ``noise_sums`` (S, 2) its
    scenes' second-difference sums [m²] (None: the predictor has none)."""

    entry: np.ndarray
    ade: np.ndarray
    fde: np.ndarray
    positions: np.ndarray
    noise_sums: np.ndarray | None = None


#: scene → predictor → its :class:`TargetErrors`, filled by :func:`evaluate` when given.
ErrorStore = dict[str, dict[str, TargetErrors]]


def speed_band_errors(windows: WindowBatch, ade: np.ndarray) -> dict[str, dict[str, float]]:
    """ADE [m] and window count per band of the targets' observed mean speed
    (``metrics.SPEED_BANDS``), ``ade`` in (entry, agent) order."""
    speed = observed_mean_speed(windows.history, windows.history_mask,
                                windows.step_s)[windows.target_mask]
    bands = {}
    for name, low, high in SPEED_BANDS:
        inside = (speed >= low) & (speed < high)
        bands[name] = {"ade": float(ade[inside].mean()) if inside.any() else float("nan"),
                       "windows": int(inside.sum())}
    return bands


def evaluate_windows(windows: WindowBatch, predictor: Predictor,
                     errors: dict[str, TargetErrors] | None = None) -> dict[str, Any]:
    """ADE, FDE, window count, near-collision rate, Trajnet++'s Col-I/Col-II and the ADE by
    observed speed of one predictor on one scene; its per-window errors into ``errors``."""
    started = time.perf_counter()
    prediction = predictor.predict(windows)
    check_prediction_shape(predictor.name, prediction.positions, windows)
    ade, fde = displacement_errors(prediction.positions, windows.future, windows.target_mask)
    if errors is not None:
        errors[predictor.name] = TargetErrors(np.nonzero(windows.target_mask)[0], ade, fde,
                                              prediction.positions, prediction.noise_sums)
    valid = np.broadcast_to(windows.agent_mask[:, :, None], prediction.positions.shape[:3])
    result = {
        "ade": float(ade.mean()) if len(ade) else float("nan"),
        "fde": float(fde.mean()) if len(fde) else float("nan"),
        "windows": len(ade),
        "by_speed": speed_band_errors(windows, ade),
        "collision_rate": near_collision_rate(prediction.positions, valid, windows.target_mask),
        **{k: v for k, v in trajnet_collision_rates(
            prediction.positions, windows.future, windows.future_mask, windows.agent_mask,
            windows.target_mask).items() if k != "targets"},
    }
    if prediction.covariance is not None:
        result["spread"] = spread_scores(prediction.positions, prediction.covariance, windows)
    logger.info("%s on %s: %d windows in %.2f s", predictor.name, windows.scene,
                len(ade), time.perf_counter() - started)
    return result


def evaluate(scenes: Mapping[str, WindowBatch], predictors: Sequence[Predictor],
             errors: ErrorStore | None = None) -> dict[str, Any]:
    """Every predictor on every scene (each one's per-window errors into ``errors``, if
    given).

    Returns:
        ``{"protocol": {...}, "scenes": {scene: {predictor: {ade, fde, windows, by_speed,
        collision_rate, col1, col2}}}, "average": {predictor: {ade, fde}}, "ground_truth":
        {scene: {collision_rate, col1, windows}}}``; the average is the mean over the listed
        scenes; the truth's Col-I is its own targets' futures against the others' futures.
    """
    results: dict[str, Any] = {
        "protocol": {"obs": OBSERVED_STEPS, "pred": HORIZON_STEPS, "step_s": ANNOTATION_STEP_S},
        "scenes": {},
        "average": {},
        "ground_truth": {},
    }
    for scene, windows in scenes.items():
        kept = None if errors is None else errors.setdefault(scene, {})
        results["scenes"][scene] = {p.name: evaluate_windows(windows, p, kept)
                                    for p in predictors}
        known = windows.agent_mask & windows.future_mask.all(axis=-1)
        results["ground_truth"][scene] = {
            "collision_rate": near_collision_rate(windows.future, windows.future_mask,
                                                  windows.target_mask),
            "col1": trajnet_collision_rates(windows.future, windows.future, windows.future_mask,
                                            known, windows.target_mask)["col1"],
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

    def cell(entry: Mapping[str, Any]) -> str:
        sd = entry.get("sd")
        if sd and (sd.get("ade") or sd.get("fde")):  # the mean over seeds ± their sd
            return (f"{entry['ade']:.{digits}f}±{sd['ade']:.{digits}f}/"
                    f"{entry['fde']:.{digits}f}±{sd['fde']:.{digits}f}")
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
                     + " | ".join(_percent(row[n], "collision_rate", 100) for n in names)
                     + " |")
    return "\n".join(lines)


def format_trajnet_collision_table(results: Mapping[str, Any]) -> str:
    """Trajnet++'s Col-I / Col-II [% of targets] per scene and predictor."""
    names = list(results["average"])
    lines = ["| scene | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for scene, row in results["scenes"].items():
        lines.append(f"| {scene} | " + " | ".join(
            f"{_percent(row[n], 'col1', 1)} / {_percent(row[n], 'col2', 1)}" for n in names)
                     + " |")
    return "\n".join(lines)


def _percent(entry: Mapping[str, Any], metric: str, scale: float) -> str:
    """``entry[metric]`` × ``scale`` [%], with ± the seeds' standard deviation if it has one."""
    sd = entry.get("sd", {}).get(metric)
    return f"{scale * entry[metric]:.2f}" + (f"±{scale * sd:.2f}" if sd else "")
