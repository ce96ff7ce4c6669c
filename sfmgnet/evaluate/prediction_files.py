"""Predictions of observation windows written out (``sfmgnet score``): a Parquet table, one
row per (window, target, predicted step), or Trajnet++'s submission format
(``sfmgnet.data.trajnet.write_predictions`` writes what :func:`trajnet_predictions` builds).

Rows are in the single process's order: start frame, then agent slot, then step.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from sfmgnet.contract import ANNOTATION_STEP_S
from sfmgnet.data.trajnet import TrajnetPrediction, TrajnetScene
from sfmgnet.evaluate.predictors import Prediction
from sfmgnet.evaluate.windows import HORIZON_STEPS, OBSERVED_STEPS, WindowBatch

#: Output formats by file suffix.
FORMATS = {".parquet": "parquet", ".ndjson": "trajnet"}


def prediction_columns(windows: WindowBatch, prediction: Prediction,
                       frame_stride: Mapping[str, int]) -> dict[str, np.ndarray]:
    """The predictions of every target of ``windows`` as columns: ``scene``, ``recording``,
    ``now_frame`` (the last observed frame), ``agent_id``, ``step`` (1-12), ``t_s`` (seconds
    after now), ``x_m``, ``y_m``, and where the predictor states a spread ``var_x_m2``,
    ``cov_xy_m2``, ``var_y_m2``; ``frame_stride``: frames per 0.4 s step of each recording."""
    entry, agent = np.nonzero(windows.target_mask)
    n = len(entry)
    stride = np.array([frame_stride[r] for r in windows.recording[entry]], np.int64)
    step = np.arange(1, HORIZON_STEPS + 1)
    columns: dict[str, np.ndarray] = {
        "scene": np.full(n * HORIZON_STEPS, windows.scene),
        "recording": np.repeat(windows.recording[entry], HORIZON_STEPS),
        "now_frame": np.repeat(windows.start_frame[entry] + (OBSERVED_STEPS - 1) * stride,
                               HORIZON_STEPS),
        "agent_id": np.repeat(windows.agent_id[entry, agent], HORIZON_STEPS),
        "step": np.tile(step, n),
        "t_s": np.tile(step * windows.step_s, n),
        "x_m": prediction.positions[entry, agent, :, 0].reshape(-1),
        "y_m": prediction.positions[entry, agent, :, 1].reshape(-1),
    }
    if prediction.covariance is not None:
        covariance = prediction.covariance[entry, agent].reshape(-1, 3)
        columns.update(var_x_m2=covariance[:, 0], cov_xy_m2=covariance[:, 1],
                       var_y_m2=covariance[:, 2])
    return columns


def write_parquet(path: Path, columns: Mapping[str, np.ndarray]) -> None:
    """``columns`` as one Parquet file (pyarrow, the ``[scale]`` extra)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({name: pa.array(values) for name, values in columns.items()}),
                   path)


def trajnet_predictions(windows: WindowBatch, prediction: Prediction,
                        frame_stride: Mapping[str, int], first_scene_id: int = 0
                        ) -> list[TrajnetPrediction]:
    """Each target of ``windows`` as a Trajnet++ scene (the target primary, its window's other
    agents beside it, the 8 observed frames then 12 predicted) with every agent's prediction,
    scene ids counting from ``first_scene_id``."""
    out = []
    for entry, agent in zip(*np.nonzero(windows.target_mask), strict=True):
        rows = [agent, *[k for k in np.flatnonzero(windows.agent_mask[entry]) if k != agent]]
        stride = frame_stride[str(windows.recording[entry])]
        frames = windows.start_frame[entry] + stride * np.arange(OBSERVED_STEPS + HORIZON_STEPS)
        ids = windows.agent_id[entry, rows]
        positions = np.concatenate([windows.history[entry, rows],
                                    np.zeros((len(rows), HORIZON_STEPS, 2))], axis=1)
        known = np.concatenate([windows.history_mask[entry, rows],
                                np.zeros((len(rows), HORIZON_STEPS), bool)], axis=1)
        # The scene starts at its first annotated frame (a window in a recording's first
        # 2.8 s starts before the file does).
        first = int(np.argmax(known.any(axis=0)))
        scene = TrajnetScene(first_scene_id + len(out), int(ids[0]), frames[first:], ids,
                             positions[:, first:], known[:, first:], 1.0 / ANNOTATION_STEP_S)
        out.append(TrajnetPrediction(scene, ids, prediction.positions[entry, rows],
                                     frames[OBSERVED_STEPS:]))
    return out
