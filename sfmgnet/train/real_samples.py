"""Real-data training samples: protocol windows as the rollout's inputs, with their futures,
and the augmentations of training (annotation noise or smoothing, rotation and mirroring)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import torch
from torch import Tensor

from sfmgnet.config import GoalConfig
from sfmgnet.evaluate.graph_predictor import network_inputs
from sfmgnet.evaluate.windows import WindowBatch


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


_AGENT_AXIS_INPUTS = ("window", "agent_mask", "goal", "group_id", "plan", "plan_mask")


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
    about the origin: every position, goal, wall, pillar, plan and future alike."""
    angle = rng.uniform(-math.pi, math.pi)
    rotation = torch.tensor([[math.cos(angle), -math.sin(angle)],
                             [math.sin(angle), math.cos(angle)]], dtype=torch.float32)
    if rng.random() < 0.5:
        rotation = rotation @ torch.tensor([[-1.0, 0.0], [0.0, 1.0]])
    x = dict(samples.inputs)
    for name in ("window", "goal", "segments", "plan"):
        x[name] = _rotate(x[name], rotation)
    x["circles"] = torch.cat([_rotate(x["circles"][..., :2], rotation), x["circles"][..., 2:]],
                             dim=-1)
    return SceneSamples(x, _rotate(samples.future, rotation), samples.target_mask,
                        samples.n_agents)
