"""Staged training (paper section 5.1): each module alone against its simulator force, then
the recombination against the total acceleration with the modules frozen.

Adam, learning rate 1e-3 and batch 16 for the modules (the paper's). The paper trains the
recombination at 0.1; in our first run that killed all 32 of its ReLU units (its output became a
constant, so the rollout ignored every module), so the default here is 1e-3 as well. The epoch
count of each stage is chosen on the dev split (best dev
loss kept, stop after ``patience`` epochs without improvement). Every stage checkpoints after
each epoch, so a run can be resumed.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from sfmgnet.contract import MODULE_NAMES
from sfmgnet.nn.modules import SFMGNet
from sfmgnet.train.samples import TARGETS, Samples

logger = logging.getLogger(__name__)

#: The stages in training order: the four modules, then the recombination.
STAGES = (*MODULE_NAMES, "recombination")

#: Test MSEs the paper reports, for the model card (net1, net2, net3, net4, total).
PAPER_TEST_MSE = {"goal": 0.0066, "obstacle": 0.5295, "pedestrian": 0.1594, "group": 0.0181,
                  "recombination": 0.2640}


@dataclass(frozen=True)
class TrainConfig:
    """Attributes:
        batch_size: samples per step (the paper: 16).
        module_lr: Adam learning rate of the modules (the paper: 1e-3).
        recombination_lr: Adam learning rate of the recombination (the paper: 0.1, which left
            every ReLU unit dead in our run; default 1e-3).
        max_epochs: upper bound per stage; patience: epochs without dev improvement before
            a stage stops.
        seed: torch seed of initialisation and shuffling.
        max_train_samples, max_eval_samples: caps on the samples drawn from the splits.
        annotation_noise_m: windows made as at inference, from 0.4 s samples with this much
            Gaussian noise [m] (see ``build_samples``); None: the simulator's exact 0.1 s
            positions.
    """

    batch_size: int = 16
    module_lr: float = 1e-3
    recombination_lr: float = 1e-3
    max_epochs: int = 6
    patience: int = 2
    seed: int = 0
    max_train_samples: int | None = 200_000
    max_eval_samples: int | None = 50_000
    annotation_noise_m: float | None = None
    stages: tuple[str, ...] = field(default=STAGES)


def _relevant(samples: Samples, stage: str) -> Tensor:
    """(1, N) bool: samples whose target exists for this stage."""
    f = samples.features
    if stage == "obstacle":
        return f.has_obstacle
    if stage == "group":
        return f.in_group
    if stage == "pedestrian":
        return f.neighbour_valid.any(dim=-1)
    return f.agent_mask


def stage_loss(net: SFMGNet, samples: Samples, stage: str) -> Tensor:
    """Mean squared error [(m/s²)²] of one stage's output against its target."""
    f = samples.features
    keep = _relevant(samples, stage)
    if stage == "goal":
        predicted, target = net.goal(f), samples.targets[:, :, TARGETS.index("goal")]
    elif stage == "obstacle":
        predicted, target = net.obstacle(f), samples.targets[:, :, TARGETS.index("obstacle")]
    elif stage == "group":
        predicted, target = net.group(f), samples.targets[:, :, TARGETS.index("group")]
    elif stage == "pedestrian":
        # net3_1..net3_9 against their own neighbour's force, and the combiner's sum.
        per_slot = net.pedestrian.per_neighbour(f)
        slot_error = ((per_slot - samples.neighbour_targets) ** 2).sum(-1)
        slot_mse = slot_error[f.neighbour_valid].mean() / 2
        combined = net.pedestrian.combined(per_slot)
        target = samples.targets[:, :, TARGETS.index("pedestrian")]
        return slot_mse + ((combined - target) ** 2)[keep].mean()
    elif stage == "recombination":
        modules = net.forces(f, torch.ones(4, dtype=samples.targets.dtype))
        predicted = net.recombination(modules.sum(dim=2))
        target = samples.targets[:, :, TARGETS.index("total")]
    else:
        raise ValueError(f"unknown stage {stage!r}; stages: {STAGES}")
    if not keep.any():
        return predicted.sum() * 0.0
    return ((predicted - target) ** 2)[keep].mean()


def evaluate_loss(net: SFMGNet, samples: Samples, stage: str, chunk: int = 8192) -> float:
    """:func:`stage_loss` over ``samples`` in chunks, weighted by chunk size."""
    total, count = 0.0, 0
    with torch.no_grad():
        for start in range(0, len(samples), chunk):
            part = samples.take(torch.arange(start, min(start + chunk, len(samples))))
            weight = int(_relevant(part, stage).sum())
            if weight:
                total += float(stage_loss(net, part, stage)) * weight
                count += weight
    return total / max(count, 1)


def _parameters(net: SFMGNet, stage: str) -> list[nn.Parameter]:
    return list(getattr(net, stage).parameters())


@dataclass
class StageResult:
    stage: str
    epochs: int
    best_epoch: int
    dev_mse: float
    test_mse: float | None = None
    seconds: float = 0.0


def train_staged(
    net: SFMGNet,
    train: Samples,
    dev: Samples,
    config: TrainConfig,
    checkpoint: Path | None = None,
    progress: Callable[[Any], Any] | None = None,
) -> list[StageResult]:
    """Train every stage in order; resumes from ``checkpoint`` if it exists."""
    torch.manual_seed(config.seed)
    done: dict[str, StageResult] = {}
    resume_stage, resume_epoch, best_state = None, 0, None
    if checkpoint is not None and checkpoint.exists():
        saved = torch.load(checkpoint, weights_only=False)
        net.load_state_dict(saved["net"])
        done = {name: StageResult(**r) for name, r in saved["done"].items()}
        resume_stage, resume_epoch = saved.get("stage"), saved.get("epoch", 0)
        best_state = saved.get("best_state")
        logger.info("resuming at stage %s epoch %d", resume_stage, resume_epoch)
    generator = torch.Generator().manual_seed(config.seed)
    for stage in config.stages:
        if stage in done:
            continue
        started = time.perf_counter()
        lr = config.recombination_lr if stage == "recombination" else config.module_lr
        optimizer = torch.optim.Adam(_parameters(net, stage), lr=lr)
        first_epoch = resume_epoch if stage == resume_stage else 0
        best = evaluate_loss(net, dev, stage) if best_state is None else best_state["dev"]
        best_epoch = best_state["epoch"] if best_state is not None else 0
        best_weights = (best_state["weights"] if best_state is not None
                        else {k: v.clone() for k, v in getattr(net, stage).state_dict().items()})
        stale = 0
        relevant = torch.nonzero(_relevant(train, stage)[0]).squeeze(-1)
        for epoch in range(first_epoch + 1, config.max_epochs + 1):
            order = relevant[torch.randperm(len(relevant), generator=generator)]
            batches = range(0, len(order), config.batch_size)
            for start in progress(batches) if progress else batches:
                loss = stage_loss(net, train.take(order[start:start + config.batch_size]), stage)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
            dev_mse = evaluate_loss(net, dev, stage)
            logger.info("stage %s epoch %d: dev MSE %.5f", stage, epoch, dev_mse)
            if dev_mse < best:
                best, best_epoch, stale = dev_mse, epoch, 0
                best_weights = {k: v.clone() for k, v in getattr(net, stage).state_dict().items()}
            else:
                stale += 1
            if checkpoint is not None:
                torch.save({"net": net.state_dict(), "done": {k: asdict(v) for k, v in
                                                              done.items()},
                            "stage": stage, "epoch": epoch,
                            "best_state": {"dev": best, "epoch": best_epoch,
                                           "weights": best_weights}}, checkpoint)
            if stale >= config.patience:
                break
        getattr(net, stage).load_state_dict(best_weights)
        done[stage] = StageResult(stage, epoch if config.max_epochs else 0, best_epoch, best,
                                  seconds=time.perf_counter() - started)
        best_state = None
        if checkpoint is not None:
            torch.save({"net": net.state_dict(), "done": {k: asdict(v) for k, v in done.items()},
                        "stage": None, "epoch": 0, "best_state": None}, checkpoint)
    return [done[s] for s in config.stages]


def write_model_card(path: Path, card: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(card, indent=2, sort_keys=True) + "\n")
