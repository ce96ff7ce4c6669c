"""Training the calibrated model on real tracks, end to end through the rollout the export
traces (``sfmgnet.nn.rollout.network_rollout``; there is no second rollout).

Samples are protocol windows exactly as a predictor receives them (``evaluate.windows``): each
scene entry holds every pedestrian annotated at the last two observed steps with the history it
has, its group, the scene's obstacles; the network inputs are built by the evaluation's own
``network_inputs`` from the observed steps alone, and every agent, target or neighbour, moves
under the model for the whole horizon (no teacher forcing). The loss is over the targets' 12
outputs at 0.4 s: Euclidean ADE plus ``fde_weight`` × FDE.

Validation is the last ``validation_fraction`` of each training recording by time: a window
trains only if it ends before the validation part starts, so no annotation is in both. The
kept weights are those of the best validation loss (scenes weighted equally).
"""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import torch
from torch import Tensor

from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.contract import DEFAULT_GOAL_SOURCE
from sfmgnet.evaluate.metrics import displacement_errors
from sfmgnet.evaluate.network_predictor import network_inputs
from sfmgnet.evaluate.windows import HORIZON_STEPS, WindowBatch
from sfmgnet.nn.calibrated import CalibratedSFMGNet
from sfmgnet.nn.modules import ABLATIONS
from sfmgnet.nn.rollout import network_rollout
from sfmgnet.physics.forces import Obstacles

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
        learn_modules: also train net2–net4's own weights (else only their strengths, the
            goal force, the clamp and the kinematic estimate).
        augment: random rotation and mirror of each step's scenes.
        noise_augment_m: largest std of Gaussian noise added to the observed annotations of
            two thirds of the training entries [m] (each draws its std uniformly from 0 to
            this), the other third smoothed (``with_annotation_noise``); the future stays as
            annotated; 0: neither.
        force_tolerance: a force is switched off after training only if that lowers the
            validation loss by more than this share (differences below it are within what
            the choice of validation windows moves; the physics is the prior, and the
            pedestrian force is what keeps predicted walkers apart).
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


@dataclass(frozen=True)
class SceneSamples:
    """A scene's entries as tensors in the rollout's input format, with their futures.

    Attributes:
        inputs: ``engine_contract.INPUTS`` name → (S, ...) float32/bool/int64 tensor.
        future: (S, A, 12, 2) [m]; target_mask: (S, A) bool.
        n_agents: (S,) real agents per entry (they come first on the agent axis).
    """

    inputs: dict[str, Tensor]
    future: Tensor
    target_mask: Tensor
    n_agents: np.ndarray

    @property
    def n_entries(self) -> int:
        return len(self.n_agents)

    def take(self, index: np.ndarray) -> SceneSamples:
        """Entries ``index``, trimmed to their largest number of agents."""
        width = max(1, int(self.n_agents[index].max()))
        picked = torch.as_tensor(index)

        def cut(name: str, value: Tensor) -> Tensor:
            if name == "module_mask":
                return value
            value = value[picked]
            return value[:, :width] if name in _AGENT_AXIS_INPUTS else value

        return SceneSamples({k: cut(k, v) for k, v in self.inputs.items()},
                            self.future[picked][:, :width], self.target_mask[picked][:, :width],
                            self.n_agents[index])


_AGENT_AXIS_INPUTS = ("window", "agent_mask", "goal", "group_id")


def scene_samples(windows: WindowBatch, goal_source: str, window_steps: int,
                  goal_config: GoalConfig | None = None) -> SceneSamples:
    """The entries of ``windows`` as training samples, built from their observed steps only
    (``network_inputs``, the predictors' own input builder)."""
    x = network_inputs(windows, goal_config or GoalConfig(), goal_source, "full", window_steps)
    inputs = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in x.items()}
    for name, value in inputs.items():
        if value.dtype == torch.float64:
            inputs[name] = value.float()
    return SceneSamples(inputs, torch.from_numpy(windows.future).float(),
                        torch.from_numpy(windows.target_mask),
                        windows.agent_mask.sum(axis=1))


def smoothed_tracks(history: np.ndarray, known: np.ndarray, passes: int = 2) -> np.ndarray:
    """``history`` (..., 8, 2) with each fully observed track smoothed by ``passes`` of the
    [1, 2, 1] / 4 kernel, its ends padded by linear extrapolation (so a straight track at
    constant speed is unchanged); tracks with a missing annotation are returned as they are."""
    smooth = history.copy()
    for _ in range(passes):
        padded = np.concatenate([2 * smooth[..., :1, :] - smooth[..., 1:2, :], smooth,
                                 2 * smooth[..., -1:, :] - smooth[..., -2:-1, :]], axis=-2)
        smooth = (padded[..., :-2, :] + 2 * padded[..., 1:-1, :] + padded[..., 2:, :]) / 4
    full = known.all(axis=-1)
    return np.where(full[..., None, None], smooth, history)


def with_annotation_noise(windows: WindowBatch, max_std_m: float, rng: np.random.Generator,
                          smooth_share: float = 1 / 3) -> WindowBatch:
    """``windows`` with the observed annotations of each entry made noisier or smoother
    than they were: a share ``smooth_share`` of the entries smoothed (``smoothed_tracks``:
    the smooth, keyframe-interpolated style of zara01's annotations), the others given
    Gaussian noise of a std drawn uniformly from [0, ``max_std_m``] [m] (eth's style and
    beyond); futures unchanged. Either way the estimate sees tracks of a wider range of
    annotation styles than its training scenes have, and learns to read the style from the
    track."""
    noise = rng.normal(0.0, 1.0, windows.history.shape) * rng.uniform(
        0.0, max_std_m, (windows.n_scenes, 1, 1, 1))
    smooth = rng.random(windows.n_scenes) < smooth_share
    history = np.where(smooth[:, None, None, None],
                       smoothed_tracks(windows.history, windows.history_mask),
                       windows.history + noise)
    return replace(windows, history=np.where(windows.history_mask[..., None], history, 0.0))


def _rotate(points: Tensor, rotation: Tensor) -> Tensor:
    """points (..., 2) @ rotation (2, 2)ᵀ."""
    return points @ rotation.T


def augmented(samples: SceneSamples, rng: np.random.Generator) -> SceneSamples:
    """The same entries rotated by a random angle and, half the time, mirrored (x → −x)
    about the origin: every position, goal, wall, pillar and future alike."""
    angle = rng.uniform(-math.pi, math.pi)
    rotation = torch.tensor([[math.cos(angle), -math.sin(angle)],
                             [math.sin(angle), math.cos(angle)]], dtype=torch.float32)
    if rng.random() < 0.5:
        rotation = rotation @ torch.tensor([[-1.0, 0.0], [0.0, 1.0]])
    x = dict(samples.inputs)
    for name in ("window", "goal", "segments"):
        x[name] = _rotate(x[name], rotation)
    x["circles"] = torch.cat([_rotate(x["circles"][..., :2], rotation), x["circles"][..., 2:]],
                             dim=-1)
    return SceneSamples(x, _rotate(samples.future, rotation), samples.target_mask,
                        samples.n_agents)


def predict(net: CalibratedSFMGNet, samples: SceneSamples, params: SFMGParams) -> Tensor:
    """(S, A, 12, 2) predicted positions of every agent [m]."""
    x = samples.inputs
    obstacles = Obstacles.of_inputs(x)
    return network_rollout(net, x["window"], x["agent_mask"], x["goal"], x["group_id"],
                           obstacles, x["module_mask"], params).positions


def displacement_loss(predicted: Tensor, samples: SceneSamples, fde_weight: float
                      ) -> tuple[Tensor, Tensor, Tensor]:
    """(loss, ADE, FDE), each the mean over the targets [m]: loss = ADE + w·FDE."""
    error_sq = ((predicted - samples.future) ** 2).sum(-1)
    error = torch.sqrt(error_sq.clamp_min(_DISTANCE_SQ_FLOOR_M2))[samples.target_mask]
    ade, fde = error.mean(dim=1).mean(), error[:, -1].mean()
    return ade + fde_weight * fde, ade, fde


def validation_errors(net: CalibratedSFMGNet, samples: Mapping[str, SceneSamples],
                      params: SFMGParams, chunk: int = 128) -> dict[str, dict[str, float]]:
    """ADE and FDE of ``net`` on each scene's samples [m], by the evaluation's own
    ``displacement_errors``."""
    errors = {}
    with torch.no_grad():
        for name, scene in samples.items():
            ade, fde = [], []
            for start in range(0, scene.n_entries, chunk):
                part = scene.take(np.arange(start, min(start + chunk, scene.n_entries)))
                predicted = predict(net, part, params).double().numpy()
                a, f = displacement_errors(predicted, part.future.double().numpy(),
                                           part.target_mask.numpy())
                ade.append(a)
                fde.append(f)
            ade_all, fde_all = np.concatenate(ade), np.concatenate(fde)
            count = len(ade_all)
            errors[name] = {"ade": float(ade_all.mean()) if count else 0.0,
                            "fde": float(fde_all.mean()) if count else 0.0, "windows": count}
    return errors


def balanced_loss(errors: Mapping[str, Mapping[str, float]], fde_weight: float) -> float:
    """The scenes' mean of ADE + ``fde_weight`` × FDE (every scene weighs the same) [m]."""
    return float(np.mean([e["ade"] + fde_weight * e["fde"] for e in errors.values()]))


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
        validation_samples[name] = scene_samples(windows.select(validation_mask),
                                                 config.goal_source, net.window_steps)
    modules = (net.obstacle, net.pedestrian, net.group)
    for module in modules:
        module.requires_grad_(config.learn_modules)
    trainable = [p for p in net.parameters() if p.requires_grad]
    optimiser = torch.optim.Adam(trainable, lr=config.lr)
    initial = validation_errors(net, validation_samples, params)
    best_loss, best_step = balanced_loss(initial, config.fde_weight), 0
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
            if config.augment:
                part = augmented(part, rng)
            part.inputs["module_mask"] = module_mask
            loss, _, _ = displacement_loss(predict(net, part, params), part, config.fde_weight)
            losses.append(loss)
        loss = torch.stack(losses).mean()
        loss.backward()
        grad_norm = float(torch.nn.utils.clip_grad_norm_(trainable, config.grad_clip))
        optimiser.step()
        train_losses.append(float(loss.detach()))
        if step % config.validate_every == 0 or step == config.steps:
            errors = validation_errors(net, validation_samples, params)
            validation_loss = balanced_loss(errors, config.fde_weight)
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
