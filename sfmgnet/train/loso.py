"""Leave one scene out: each real scene scored only by models that never saw it, trained on
the others with several seeds (every setting chosen on the training scenes' validation parts);
the tables give each number as the mean and standard deviation over the seeds."""

from __future__ import annotations

import hashlib
import json
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sfmgnet.config import GoalConfig
from sfmgnet.evaluate.harness import evaluate
from sfmgnet.evaluate.network_predictor import SFMGNetPredictor
from sfmgnet.evaluate.predictors import Predictor
from sfmgnet.evaluate.registry import ALL_SUFFIXES
from sfmgnet.evaluate.sfmg_baseline import baseline_predictors
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.nn.calibrated import CalibratedSFMGNet
from sfmgnet.nn.weights import CARD_NAME, WEIGHTS_NAME, load_network
from sfmgnet.train.calibrate import train_real_model, windows_sha256, write_real_model
from sfmgnet.train.real import RealTrainConfig

logger = logging.getLogger(__name__)


def fold_predictors(net: CalibratedSFMGNet, goal_source: str) -> list[Predictor]:
    """The fold's model and its ablations: sfmgnet, sfmgnet-att, -abr, -abrpr, and
    -kinematic (every force off: where the error goes without the physics)."""
    net = net.double().eval()
    return [SFMGNetPredictor(net, "sfmgnet" + suffix, ablation, goal_config=GoalConfig(),
                             goal_source=goal_source)
            for suffix, ablation in ALL_SUFFIXES.items()]


def seed_folder(out: Path, held_out: str, seed: int) -> Path:
    """Where the fold model of ``held_out`` trained with ``seed`` is written."""
    return out / held_out / f"seed{seed}"


def mean_over_seeds(rows: Sequence[Any]) -> Any:
    """The mean of each number of ``rows`` (the same nested dicts, one per seed), with an
    ``"sd"`` beside the numbers of each dict (their standard deviation over the seeds, ddof
    1; 0 for one seed)."""
    first = rows[0]
    if isinstance(first, dict):
        merged = {key: mean_over_seeds([row[key] for row in rows]) for key in first}
        numbers = {key: float(np.std([row[key] for row in rows], ddof=1)) if len(rows) > 1
                   else 0.0 for key, value in first.items()
                   if isinstance(value, float | int) and not isinstance(value, bool)}
        return {**merged, "sd": numbers} if numbers else merged
    if isinstance(first, float | int) and not isinstance(first, bool):
        return float(np.mean(rows))
    return first


def reusable_fold_card(folder: Path, training: Mapping[str, WindowBatch], init: Path | None,
                       config: RealTrainConfig) -> dict[str, Any] | None:
    """The card of the fold model in ``folder`` when it was trained exactly as asked (the same
    training windows, start weights and settings, seed included), else None: only such a
    model may stand in for a training that would give it again."""
    card_path, weights = folder / CARD_NAME, folder / WEIGHTS_NAME
    if not (card_path.is_file() and weights.is_file()):
        return None
    try:
        card = json.loads(card_path.read_text())
    except (OSError, ValueError):
        return None
    wanted_init = None if init is None else hashlib.sha256(init.read_bytes()).hexdigest()
    started_from = card.get("initialised_from") or {}
    same = (card.get("train_config") == config.to_dict()
            and card.get("training_data", {}).get("content_sha256") == windows_sha256(training)
            and started_from.get("sha256") == wanted_init
            and card.get("weights_sha256") == hashlib.sha256(weights.read_bytes()).hexdigest())
    return card if same else None


def train_and_score(held_out: str, seed: int, scenes: Mapping[str, WindowBatch],
                    init: Path | None, config: RealTrainConfig, out: Path | None,
                    progress: Callable[[dict[str, Any]], None] | None = None,
                    resume: bool = False) -> tuple[dict[str, Any], dict[str, Any]]:
    """Train the fold model of ``held_out`` with ``seed`` on the other scenes and score it
    on ``held_out``: (its predictors' rows of the evaluation, the fold's record). Runs on one
    torch thread, whichever process it is in, so its numbers do not depend on ``jobs``.
    With ``resume``, a model already in its folder that was trained exactly so (see
    :func:`reusable_fold_card`) is scored instead of trained again."""
    torch.set_num_threads(1)
    started = time.perf_counter()
    training = {name: w for name, w in scenes.items() if name != held_out}
    seeded = replace(config, seed=seed)
    card = None
    if resume and out is not None:
        card = reusable_fold_card(seed_folder(out, held_out, seed), training, init, seeded)
    if card is not None:
        net = load_network(seed_folder(out, held_out, seed) / WEIGHTS_NAME)
        source, losses, best_step = (card["goal_source"], card["validation_loss_of_choices"],
                                     card["best_step"])
        logger.info("fold %s, seed %d: reusing the model trained before", held_out, seed)
    else:
        result, source, losses = train_real_model(training, init, seeded, progress)
        net, best_step = result.net, result.best_step
        if out is not None:
            write_real_model(result, source, losses, training, init, seeded,
                             seed_folder(out, held_out, seed))
    scored = evaluate({held_out: scenes[held_out]}, fold_predictors(net, source))
    record = {"training_scenes": list(training), "goal_source": source,
              "validation_loss_of_choices": losses, "best_step": best_step,
              "constants": net.constants(), "reused": card is not None,
              "seconds": round(time.perf_counter() - started, 1) if card is None
              else card["seconds"]}
    logger.info("fold %s, seed %d: %s", held_out, seed, scored["scenes"][held_out]["sfmgnet"])
    return scored["scenes"][held_out], record


def leave_one_scene_out(scenes: Mapping[str, WindowBatch], init: Path | None,
                        config: RealTrainConfig, seeds: Sequence[int] = (0,),
                        baselines: Sequence[Predictor] = (), out: Path | None = None,
                        progress: Callable[[dict[str, Any]], None] | None = None,
                        jobs: int = 1, resume: bool = False) -> dict[str, Any]:
    """For each scene, models trained on the others (one per seed; settings and goal source
    chosen on their validation parts) evaluated on it; ``baselines`` (e.g. cv, cv3, the
    synthetic model) beside them on the same windows.

    Args:
        jobs: (fold, seed) trainings run at once, each in its own process (1: in this
            process, one after the other, with ``progress``); every training runs on one torch
            thread, so the result does not depend on it.

    Returns:
        ``sfmgnet evaluate``'s JSON shape over the held-out scenes, each network predictor's
        numbers the mean over the seeds with their ``"sd"``, and ``"folds"``: per scene and
        seed, what its model was trained on, its goal source, constants and training time.
    """
    if len(scenes) < 2:
        raise ValueError("scenes: leave-one-scene-out needs at least two scenes")
    if not seeds:
        raise ValueError("seeds: at least one")
    baselines = list(baselines) or [p for name, p in baseline_predictors().items()
                                    if name in ("cv", "cv3")]
    tasks = [(held_out, seed) for held_out in scenes for seed in seeds]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(train_and_score, held_out, seed, dict(scenes), init, config,
                                   out, None, resume) for held_out, seed in tasks]
            done = [future.result() for future in futures]
    else:
        done = [train_and_score(held_out, seed, scenes, init, config, out, progress, resume)
                for held_out, seed in tasks]
    trained = dict(zip(tasks, done, strict=True))
    merged: dict[str, Any] = {}
    folds: dict[str, Any] = {}
    for held_out, windows in scenes.items():
        fold = evaluate({held_out: windows}, baselines)
        fold["scenes"][held_out].update(mean_over_seeds(
            [trained[held_out, seed][0] for seed in seeds]))
        folds[held_out] = {f"seed{seed}": trained[held_out, seed][1] for seed in seeds}
        if not merged:
            merged = fold
        else:
            merged["scenes"].update(fold["scenes"])
            merged["ground_truth"].update(fold["ground_truth"])
    names = list(next(iter(merged["scenes"].values())))
    merged["average"] = {name: {metric: float(np.mean([row[name][metric]
                                                      for row in merged["scenes"].values()]))
                                for metric in ("ade", "fde")} for name in names}
    merged["protocol"]["name"] = "leave-one-scene-out"
    merged["seeds"] = list(seeds)
    merged["folds"] = folds
    merged["train_config"] = config.to_dict()
    return merged
