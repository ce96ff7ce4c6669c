"""Training the calibrated model on real tracks, end to end through the rollout the export
traces (``sfmgnet.nn.rollout.network_rollout``; there is no second rollout).

Samples are protocol windows exactly as a predictor receives them (``evaluate.windows``): each
scene entry holds every pedestrian annotated at the last two observed steps with the history it
has, its group, the scene's obstacles; the network inputs are built by the evaluation's own
``network_inputs`` from the observed steps alone, and every agent, target or neighbour, moves
under the model for the whole horizon, except in a share ``known_future_share`` of the entries,
where a random half of the targets move along their true futures as plans (the case a robot's
plan creates: ``sfmgnet.train.interaction_signal``). The loss is over the predicted targets'
12 outputs at 0.4 s: Euclidean ADE plus ``fde_weight`` × FDE, plus ``collision_weight`` × the
collision penalty (predicted pairs closer than the truth allows).

Validation is the last ``validation_fraction`` of each training recording by time: a window
trains only if it ends before the validation part starts, so no annotation is in both. Each
validation entry is predicted twice, as it is and with a fixed random half of its targets on
their true futures; the validation objective is the mean of the two losses plus the collision
term, scenes weighted equally, and the kept weights are those of its best value.
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from sfmgnet.config import SFMGParams
from sfmgnet.contract import ABLATIONS, DEFAULT_GOAL_SOURCE
from sfmgnet.evaluate.metrics import displacement_errors
from sfmgnet.evaluate.windows import HORIZON_STEPS, WindowBatch
from sfmgnet.nn.calibrated import CalibratedSFMGNet
from sfmgnet.nn.rollout import network_rollout
from sfmgnet.physics.forces import Obstacles
from sfmgnet.train.interaction_signal import (
    COMFORT_DISTANCE_M,
    collision_penalty,
    with_known_futures,
)
from sfmgnet.train.real_samples import (
    SceneSamples,
    augmented,
    scene_samples,
    with_annotation_noise,
)

__all__ = ["RealTrainConfig", "SceneSamples", "scene_samples", "train_calibrated"]

logger = logging.getLogger(__name__)

#: Floor under a squared distance before its square root, so the gradient of a perfect
#: prediction stays finite [m²].
_DISTANCE_SQ_FLOOR_M2 = 1e-8


@dataclass(frozen=True)
class RealTrainConfig:
    """Settings of real-data training (chosen on the training scenes' validation parts).

    Attributes:
        steps: optimiser steps.
        entries_per_scene: scene entries (start frames) drawn from each training scene per
            step: every scene weighs the same whatever its number of windows (univ has ten
            times the others').
        lr: Adam learning rate; grad_clip: largest gradient norm.
        fde_weight: weight of the FDE beside the ADE in the loss.
        validation_fraction: share of each training recording, by time, kept for validation.
        validate_every: steps between validations.
        goal_source: where the goal direction comes from (``contract.GOAL_SOURCES``).
        learn_modules: also train net2's own weights, the synthetic-trained obstacle profile
            (else only its strength; net3 and net4 of this model, the anticipation kernels and
            the formation gains, are always trained, as are the goal force, the clamp, the
            standing speed and the kinematic estimate).
        augment: random rotation and mirror of each step's scenes.
        noise_augment_m: largest std of Gaussian noise added to the observed annotations of
            two thirds of the training entries [m] (each draws its std uniformly from 0 to
            this), the other third smoothed (``with_annotation_noise``); the future stays as
            annotated; 0: neither.
        force_tolerance: a force is switched off after training only if that lowers the
            validation loss by more than this share (differences below it are within what
            the choice of validation windows moves; the physics is the prior, and the
            pedestrian force is what keeps predicted walkers apart).
        known_future_share: share of the training entries in which a random half of the
            targets move along their true futures (``interaction_signal``).
        collision_weight: weight of the collision penalty [m per m] in the loss (10: at 1 the
            penalty moved nothing on the validation parts; with the 0.5 m comfort cap, 10 took
            the univ fold's Col-I from 5.7 % to 2.8 % at equal ADE).
        comfort_m: cap on the threshold of a pair whose true futures are known
            (``interaction_signal.collision_penalty``) [m].
        seed: torch and numpy seed.
    """

    steps: int = 500
    entries_per_scene: int = 12
    lr: float = 3e-3
    grad_clip: float = 1.0
    fde_weight: float = 0.5
    validation_fraction: float = 0.2
    validate_every: int = 100
    goal_source: str = DEFAULT_GOAL_SOURCE
    learn_modules: bool = False
    augment: bool = True
    noise_augment_m: float = 0.08
    force_tolerance: float = 0.005
    known_future_share: float = 0.5
    collision_weight: float = 10.0
    comfort_m: float = COMFORT_DISTANCE_M
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def recording_stride(start_frames: np.ndarray) -> int:
    """Frames per annotation step of one recording: the most common gap between its distinct
    start frames (consecutive annotation steps)."""
    frames = np.unique(start_frames)
    if len(frames) < 2:
        return 1
    gaps, counts = np.unique(np.diff(frames), return_counts=True)
    return int(gaps[np.argmax(counts)])


def time_split(windows: WindowBatch, validation_fraction: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Boolean (S,) masks of the training and validation entries: per recording, entries
    starting in the last ``validation_fraction`` of its start frames validate, entries whose
    20 steps end before that part trains; the windows straddling the cut are in neither."""
    train = np.zeros(windows.n_scenes, bool)
    validation = np.zeros(windows.n_scenes, bool)
    for name in np.unique(windows.recording):
        mine = windows.recording == name
        frames = windows.start_frame[mine]
        stride = recording_stride(frames)
        cut = np.quantile(frames, 1.0 - validation_fraction)
        span = (windows.history.shape[2] + HORIZON_STEPS - 1) * stride
        validation[mine] = frames >= cut
        train[mine] = frames + span < cut
    return train, validation


def predict(net: CalibratedSFMGNet, samples: SceneSamples, params: SFMGParams) -> Tensor:
    """(S, A, 12, 2) predicted positions of every agent [m]."""
    x = samples.inputs
    obstacles = Obstacles.of_inputs(x)
    return network_rollout(net, x["window"], x["agent_mask"], x["goal"], x["group_id"],
                           obstacles, x["module_mask"], params, plan=x["plan"],
                           plan_mask=x["plan_mask"]).positions


def displacement_loss(predicted: Tensor, samples: SceneSamples, fde_weight: float
                      ) -> tuple[Tensor, Tensor, Tensor]:
    """(loss, ADE, FDE), each the mean over the predicted targets (not on a plan) [m]:
    loss = ADE + w·FDE."""
    error_sq = ((predicted - samples.future) ** 2).sum(-1)
    scored = samples.target_mask & ~samples.inputs["plan_mask"]
    error = torch.sqrt(error_sq.clamp_min(_DISTANCE_SQ_FLOOR_M2))[scored]
    ade, fde = error.mean(dim=1).mean(), error[:, -1].mean()
    return ade + fde_weight * fde, ade, fde


def without_plans(samples: SceneSamples) -> SceneSamples:
    """The same entries with nobody on a plan."""
    x = dict(samples.inputs)
    x["plan_mask"] = torch.zeros_like(x["plan_mask"])
    return SceneSamples(x, samples.future, samples.target_mask, samples.n_agents)


def validation_set(windows: WindowBatch, goal_source: str, window_steps: int,
                   seed: int = 0) -> SceneSamples:
    """Validation entries with a fixed random half of their targets' true futures as plans
    (every entry; ``without_plans`` gives the unconditional copy)."""
    return with_known_futures(scene_samples(windows, goal_source, window_steps),
                              np.random.default_rng(seed), entry_share=1.0)


def _scored_errors(net: CalibratedSFMGNet, part: SceneSamples, params: SFMGParams
                   ) -> tuple[np.ndarray, np.ndarray, Tensor]:
    """Per predicted target ADE and FDE [m] (``displacement_errors``) and the positions."""
    predicted = predict(net, part, params)
    scored = (part.target_mask & ~part.inputs["plan_mask"]).numpy()
    ade, fde = displacement_errors(predicted.double().numpy(), part.future.double().numpy(),
                                   scored)
    return ade, fde, predicted


def validation_errors(net: CalibratedSFMGNet, samples: Mapping[str, SceneSamples],
                      params: SFMGParams, chunk: int = 128,
                      comfort_m: float = COMFORT_DISTANCE_M) -> dict[str, dict[str, float]]:
    """Per scene [m]: ADE and FDE of ``net`` with nobody on a plan, ``known_ade`` and
    ``known_fde`` of the targets not on a plan where the others' true futures are given
    (``validation_set``), and the collision penalty of the plain rollout (with
    ``comfort_m``)."""
    errors = {}
    with torch.no_grad():
        for name, scene in samples.items():
            plain, known, penalty = ([], []), ([], []), []
            for start in range(0, scene.n_entries, chunk):
                part = scene.take(np.arange(start, min(start + chunk, scene.n_entries)))
                ade, fde, predicted = _scored_errors(net, without_plans(part), params)
                plain[0].append(ade)
                plain[1].append(fde)
                movers = int(part.inputs["agent_mask"].sum())
                penalty.append((float(collision_penalty(predicted, without_plans(part),
                                                        comfort_m)) * movers, movers))
                ade, fde, _ = _scored_errors(net, part, params)
                known[0].append(ade)
                known[1].append(fde)
            ade_all, fde_all = np.concatenate(plain[0]), np.concatenate(plain[1])
            known_ade, known_fde = np.concatenate(known[0]), np.concatenate(known[1])
            errors[name] = {"ade": _mean(ade_all), "fde": _mean(fde_all),
                            "known_ade": _mean(known_ade), "known_fde": _mean(known_fde),
                            "collision": sum(p for p, _ in penalty)
                            / max(1, sum(n for _, n in penalty)),
                            "windows": len(ade_all)}
    return errors


def _mean(values: np.ndarray) -> float:
    return float(values.mean()) if len(values) else 0.0


def balanced_loss(errors: Mapping[str, Mapping[str, float]], fde_weight: float,
                  collision_weight: float = 0.0) -> float:
    """The validation objective [m]: over the scenes (each weighing the same), the mean of
    the plain and the known-future losses ADE + ``fde_weight`` × FDE, plus
    ``collision_weight`` × the collision penalty."""
    return float(np.mean([
        (e["ade"] + fde_weight * e["fde"] + e["known_ade"] + fde_weight * e["known_fde"]) / 2
        + collision_weight * e["collision"] for e in errors.values()]))


@dataclass
class RealTrainResult:
    """What training gave: the kept network, its validation errors, the validation history and
    the training loss of every step."""

    net: CalibratedSFMGNet
    best_step: int
    validation: dict[str, dict[str, float]]
    initial_validation: dict[str, dict[str, float]]
    history: list[dict[str, Any]]
    train_losses: list[float]
    seconds: float


def train_calibrated(net: CalibratedSFMGNet, scenes: Mapping[str, WindowBatch],
                     config: RealTrainConfig,
                     progress: Callable[[dict[str, Any]], None] | None = None
                     ) -> RealTrainResult:
    """Train ``net`` (float32, in place) on the training parts of ``scenes``; keep the weights
    of the best validation loss.

    Raises:
        ValueError: no scenes, or a scene with no training or validation windows.
    """
    if not scenes:
        raise ValueError("scenes: no training scenes")
    started = time.perf_counter()
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    params = SFMGParams()
    net = net.float().train()
    train_windows, validation_samples = {}, {}
    for name, windows in scenes.items():
        train_mask, validation_mask = time_split(windows, config.validation_fraction)
        if not train_mask.any() or not validation_mask.any():
            raise ValueError(f"scenes: {name} has no training or no validation windows")
        train_windows[name] = windows.select(train_mask)
        validation_samples[name] = validation_set(windows.select(validation_mask),
                                                  config.goal_source, net.window_steps)
    net.obstacle.requires_grad_(config.learn_modules)
    trainable = [p for p in net.parameters() if p.requires_grad]
    optimiser = torch.optim.Adam(trainable, lr=config.lr)
    initial = validation_errors(net, validation_samples, params, comfort_m=config.comfort_m)
    best_loss = balanced_loss(initial, config.fde_weight, config.collision_weight)
    best_step = 0
    best_state = copy.deepcopy(net.state_dict())
    best = initial
    history: list[dict[str, Any]] = [{"step": 0, "validation": initial}]
    module_mask = torch.tensor(ABLATIONS["full"])
    train_losses: list[float] = []
    for step in range(1, config.steps + 1):
        optimiser.zero_grad()
        losses = []
        for windows in train_windows.values():
            index = rng.choice(windows.n_scenes, min(config.entries_per_scene,
                                                     windows.n_scenes), replace=False)
            chosen = windows.select(index)
            if config.noise_augment_m > 0:
                chosen = with_annotation_noise(chosen, config.noise_augment_m, rng)
            part = scene_samples(chosen, config.goal_source, net.window_steps)
            part = part.take(np.arange(part.n_entries))  # trimmed to its own largest scene
            part = with_known_futures(part, rng, config.known_future_share)
            if config.augment:
                part = augmented(part, rng)
            part.inputs["module_mask"] = module_mask
            predicted = predict(net, part, params)
            loss, _, _ = displacement_loss(predicted, part, config.fde_weight)
            if config.collision_weight > 0:
                loss = loss + config.collision_weight * collision_penalty(predicted, part,
                                                                          config.comfort_m)
            losses.append(loss)
        loss = torch.stack(losses).mean()
        loss.backward()
        grad_norm = float(torch.nn.utils.clip_grad_norm_(trainable, config.grad_clip))
        optimiser.step()
        train_losses.append(float(loss.detach()))
        if step % config.validate_every == 0 or step == config.steps:
            errors = validation_errors(net, validation_samples, params,
                                       comfort_m=config.comfort_m)
            validation_loss = balanced_loss(errors, config.fde_weight, config.collision_weight)
            entry = {"step": step, "train_loss": float(loss.detach()), "grad_norm": grad_norm,
                     "validation": errors, "validation_loss": validation_loss,
                     "constants": net.constants()}
            history.append(entry)
            if validation_loss < best_loss:
                best_loss, best_step, best = validation_loss, step, errors
                best_state = copy.deepcopy(net.state_dict())
            logger.info("step %d: train loss %.4f, validation %.4f (best %.4f at %d)", step,
                        float(loss.detach()), validation_loss, best_loss, best_step)
            if progress is not None:
                progress(entry)
    net.load_state_dict(best_state)
    return RealTrainResult(net.eval(), best_step, best, initial, history, train_losses,
                           time.perf_counter() - started)
