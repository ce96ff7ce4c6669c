"""`sfmgnet train --real-scenes`: the calibrated model trained on real scenes, its card, and
the choices made on the training scenes' validation parts (the goal source, the forces kept).
The leave-one-scene-out protocol is ``sfmgnet.train.loso``."""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

import sfmgnet
from sfmgnet.config import SFMGParams
from sfmgnet.contract import GOAL_SOURCES
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.nn.calibrated import CalibratedSFMGNet
from sfmgnet.nn.modules import MODULES, SFMGNet
from sfmgnet.nn.weights import CARD_NAME, WEIGHTS_NAME, load_network, save_network
from sfmgnet.train.real import (
    RealTrainConfig,
    RealTrainResult,
    SceneSamples,
    balanced_loss,
    time_split,
    train_calibrated,
    validation_errors,
    validation_set,
)

logger = logging.getLogger(__name__)



def initial_network(init: Path | None) -> CalibratedSFMGNet:
    """The calibrated model around the synthetic-trained modules at ``init`` (the paper's
    physics as the prior), or around untrained ones.

    Raises:
        ValueError: ``init`` holds weights that are not the synthetic model's.
    """
    if init is None:
        return CalibratedSFMGNet(SFMGNet())
    synthetic = load_network(init, torch.float32)
    if not isinstance(synthetic, SFMGNet):
        raise ValueError(f"init: {init} holds {synthetic.architecture} weights; the real-data "
                         "model starts from the synthetic-trained modules")
    return CalibratedSFMGNet(synthetic)


def choose_goal_source(net: CalibratedSFMGNet, scenes: Mapping[str, WindowBatch],
                       config: RealTrainConfig, sources: Sequence[str] = GOAL_SOURCES
                       ) -> tuple[str, dict[str, float]]:
    """The goal source with the lowest validation loss on the training scenes' validation
    parts (scenes weighted equally), and each source's loss."""
    losses = {source: validation_loss(net, validation_samples(scenes, config, source,
                                                              net.window_steps), config)
              for source in sources}
    best = min(losses, key=losses.__getitem__)
    return best, losses


def validation_samples(scenes: Mapping[str, WindowBatch], config: RealTrainConfig,
                       goal_source: str, window_steps: int) -> dict[str, SceneSamples]:
    """Each training scene's validation part as samples with goals from ``goal_source``."""
    samples = {}
    for name, windows in scenes.items():
        _, validation = time_split(windows, config.validation_fraction)
        samples[name] = validation_set(windows.select(validation), goal_source, window_steps)
    return samples


def validation_loss(net: CalibratedSFMGNet, samples: Mapping[str, SceneSamples],
                    config: RealTrainConfig) -> float:
    """The validation objective (``balanced_loss``), the scenes weighted equally."""
    return balanced_loss(validation_errors(net.float(), samples, SFMGParams(),
                                           comfort_m=config.comfort_m),
                         config.fde_weight, config.collision_weight)


def choose_forces(net: CalibratedSFMGNet, scenes: Mapping[str, WindowBatch],
                  config: RealTrainConfig, goal_source: str) -> dict[str, float]:
    """Backward elimination on the training scenes' validation parts: switch off, one at a
    time, the force whose removal lowers the validation loss most, while that lowers it by
    more than ``config.force_tolerance`` (a share); the result is in ``net.force_enabled``.
    Returns the loss of the full model and of each removal tried ("without X", "then
    without Y" for a removal tried after X was switched off)."""
    samples = validation_samples(scenes, config, goal_source, net.window_steps)
    losses = {"full": validation_loss(net, samples, config)}
    best, prefix = losses["full"], "without"
    while True:
        trials = {}
        for k in np.flatnonzero(net.force_enabled.numpy()):
            net.force_enabled[k] = 0.0
            trials[int(k)] = validation_loss(net, samples, config)
            net.force_enabled[k] = 1.0
            losses[f"{prefix} {MODULES[k]}"] = trials[int(k)]
        if not trials or min(trials.values()) >= best * (1.0 - config.force_tolerance):
            return losses
        k = min(trials, key=trials.__getitem__)
        best = trials[k]
        net.force_enabled[k] = 0.0
        prefix = f"{prefix} {MODULES[k]}, then without"


def train_real_model(scenes: Mapping[str, WindowBatch], init: Path | None,
                     config: RealTrainConfig,
                     progress: Callable[[dict[str, Any]], None] | None = None
                     ) -> tuple[RealTrainResult, str, dict[str, float]]:
    """Train on ``scenes``, then choose the goal source on their validation parts.

    Returns:
        (the training result, the chosen goal source, each source's validation loss).
    """
    result = train_calibrated(initial_network(init), scenes, config, progress)
    source, losses = choose_goal_source(result.net, scenes, config)
    logger.info("goal source chosen on validation: %s (%s)", source, losses)
    forces = choose_forces(result.net, scenes, config, source)
    logger.info("forces kept on validation: %s (%s)", result.net.constants(), forces)
    return result, source, {**{f"goal source {k}": v for k, v in losses.items()},
                            **{f"forces {k}": v for k, v in forces.items()}}


def windows_sha256(scenes: Mapping[str, WindowBatch]) -> str:
    """SHA-256 of the training windows' observed and future positions, scene by scene."""
    digest = hashlib.sha256()
    for name, windows in scenes.items():
        digest.update(name.encode())
        for array in (windows.history, windows.history_mask, windows.future,
                      windows.future_mask, windows.target_mask):
            digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def write_real_model(result: RealTrainResult, goal_source: str,
                     goal_losses: Mapping[str, float], scenes: Mapping[str, WindowBatch],
                     init: Path | None, config: RealTrainConfig, out: Path) -> dict[str, Any]:
    """Save the weights to ``out/sfmgnet.pt`` and their card ``out/sfmgnet.train.json``."""
    out.mkdir(parents=True, exist_ok=True)
    weights = out / WEIGHTS_NAME
    save_network(result.net, weights)
    card = {
        "model": "sfmgnet",
        "architecture": result.net.architecture,
        "code_version": sfmgnet.__version__,
        "weights_sha256": hashlib.sha256(weights.read_bytes()).hexdigest(),
        "parameters": sum(p.numel() for p in result.net.parameters()),
        "training_scenes": list(scenes),
        "training_data": {"kind": "real", "scenes": list(scenes),
                          "windows": {name: w.n_windows for name, w in scenes.items()},
                          "content_sha256": windows_sha256(scenes)},
        "train_config": config.to_dict(),
        "initialised_from": None if init is None else {
            "path": str(init), "sha256": hashlib.sha256(init.read_bytes()).hexdigest()},
        "goal_source": goal_source,
        "validation_loss_of_choices": dict(goal_losses),
        "window_steps": result.net.window_steps,
        "constants": result.net.constants(),
        "best_step": result.best_step,
        "validation": result.validation,
        "initial_validation": result.initial_validation,
        "seconds": round(result.seconds, 1),
    }
    (out / CARD_NAME).write_text(json.dumps(card, indent=2) + "\n")
    return card
