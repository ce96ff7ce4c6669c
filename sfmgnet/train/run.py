"""`sfmgnet train`: build the samples, train every stage, measure, save weights and card."""

from __future__ import annotations

import hashlib
import json
import logging
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

import sfmgnet
from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.contract import GOAL_DISTANCE_M
from sfmgnet.nn.features import WINDOW_STEPS
from sfmgnet.nn.modules import SFMGNet
from sfmgnet.nn.weights import CARD_NAME, WEIGHTS_NAME
from sfmgnet.sim.crowd import SyntheticCrowd
from sfmgnet.train.samples import build_samples
from sfmgnet.train.staged import (
    PAPER_TEST_MSE,
    STAGES,
    TrainConfig,
    evaluate_loss,
    train_staged,
)

logger = logging.getLogger(__name__)



def train_model(data: Path, out: Path, config: TrainConfig, checkpoint: Path | None,
                progress: Callable[[Any], Any] | None = None,
                init: Path | None = None) -> dict[str, Any]:
    """Train on the crowd file ``data``; write ``out/sfmgnet.pt`` and its card. Returns it.

    Args:
        init: start from these weights (with ``config.stages`` naming the stages to train
            again, each re-initialised first).
    """
    started = time.perf_counter()
    crowd = SyntheticCrowd.load(data)
    params, goal_config = SFMGParams(**crowd.metadata["sfmg"]), GoalConfig()
    train, dev, test = (
        build_samples(crowd, split, goal_config, params,
                      config.max_train_samples if split == "train" else config.max_eval_samples,
                      config.seed, config.annotation_noise_m)
        for split in ("train", "dev", "test"))
    built = time.perf_counter()
    torch.manual_seed(config.seed)
    net = SFMGNet()
    if init is not None:
        # Stages trained again start fresh (their architecture may have changed); every other
        # weight must come from ``init``.
        kept = {key: value for key, value in torch.load(init, weights_only=True).items()
                if key.split(".")[0] not in config.stages}
        missing, unexpected = net.load_state_dict(kept, strict=False)
        if unexpected or any(key.split(".")[0] not in config.stages for key in missing):
            raise ValueError(f"init: {init} does not match SFMGNet outside the stages "
                             f"trained again (missing {missing}, unexpected {unexpected})")
    results = train_staged(net, train, dev, config, checkpoint, progress)
    for result in results:
        result.test_mse = evaluate_loss(net, test, result.stage)
    out.mkdir(parents=True, exist_ok=True)
    weights = out / WEIGHTS_NAME
    torch.save(net.state_dict(), weights)
    stages = {r.stage: {"epochs": r.epochs, "best_epoch": r.best_epoch,
                        "dev_mse": r.dev_mse, "test_mse": r.test_mse,
                        "paper_test_mse": PAPER_TEST_MSE[r.stage],
                        "seconds": round(r.seconds, 1)} for r in results}
    if init is not None and (init.parent / CARD_NAME).is_file():
        # Stages kept from the initial weights keep the measurements of their own run.
        inherited = json.loads((init.parent / CARD_NAME).read_text()).get("stages", {})
        stages = {**{k: {**v, "from": str(init)} for k, v in inherited.items()
                     if k not in stages}, **stages}
    stages = {name: stages[name] for name in STAGES if name in stages}
    card = {
        "model": "sfmgnet",
        "code_version": sfmgnet.__version__,
        "weights_sha256": hashlib.sha256(weights.read_bytes()).hexdigest(),
        "parameters": sum(p.numel() for p in net.parameters()),
        "training_data": {"path": str(data), "content_sha256": crowd.metadata["content_sha256"],
                          "seed": crowd.metadata["seed"], "runs": crowd.n_runs},
        "samples": {"train": len(train), "dev": len(dev), "test": len(test)},
        "train_config": asdict(config),
        "initialised_from": None if init is None else {
            "path": str(init), "sha256": hashlib.sha256(init.read_bytes()).hexdigest()},
        "goal_config": goal_config.to_dict(),
        "sfmg_params": params.to_dict(),
        "window_steps": WINDOW_STEPS,
        "dt_s": crowd.dt_s,
        "goal_distance_m": GOAL_DISTANCE_M,
        "stages": stages,
        "seconds": {"samples": round(built - started, 1),
                    "total": round(time.perf_counter() - started, 1)},
    }
    from sfmgnet.train.staged import write_model_card

    write_model_card(out / CARD_NAME, card)
    return card
