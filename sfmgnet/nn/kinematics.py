"""How fast and where each walker is now, estimated from its whole observed track.

The real-data model's rollout starts from this estimate and, with every force at zero, is
constant velocity from it: a kinematic extrapolation is the floor the forces build on.

The track is the window's positions every 0.4 s (the annotation step), eight of them: the
2.8 s the protocol observes. Some recordings are annotated noisily (there an average over many
displacements wins), others smoothly (there the last displacement wins), and many people stand
or shuffle. A small network reads statistics of the track itself, which tell these apart, and
outputs

- softmax weights w_k over the seven displacements d_k: v̂ = g Σ_k w_k d_k / 0.4 s, with a speed
  gain g ∈ (0, 2) (g → 0 keeps a shuffling walker in place);
- a correction of the start position, p̂ = p_7 + Σ_k u_k (p_k − p_7) (a smoother's estimate of
  where the walker is, rather than the last noisy annotation);
- the desired speed as a factor of |v̂|, v⁰ = q |v̂|, q ∈ (0, 2).

Everything is a function of rotation-invariant statistics times the track's own vectors, so the
estimate rotates and mirrors with the track, and it is torch only (ONNX-exportable: no Python
branching on values). Initialised to cv3's estimate (the mean of the last three displacements,
g = q = 1, u = 0).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor, nn

from sfmgnet.contract import ANNOTATION_STEP_S, SIM_STEPS_PER_ANNOTATION

#: Observed annotations the estimate reads (the protocol's 8 observed steps, 2.8 s).
TRACK_ANNOTATIONS = 8
#: Window length at 0.1 s that covers them: 7 × 4 + 1 = 29 positions (2.8 s).
TRACK_WINDOW_STEPS = (TRACK_ANNOTATIONS - 1) * SIM_STEPS_PER_ANNOTATION + 1
#: Number of track statistics the estimate reads.
N_STATISTICS = 6
#: Length scale that keeps the ratios finite for a walker standing still [m per 0.4 s step]
#: (2 cm: below the annotation noise of these recordings).
_STEP_FLOOR_M = 0.02


class Kinematics(NamedTuple):
    """The estimate for every agent.

    Attributes:
        position: (S, A, 2) p̂, where the rollout starts [m].
        velocity: (S, A, 2) v̂ [m/s].
        desired_speed: (S, A) v⁰ [m/s].
    """

    position: Tensor
    velocity: Tensor
    desired_speed: Tensor


def annotated_track(window: Tensor) -> Tensor:
    """(S, A, 8, 2): every 4th window position back from "now", the 0.4 s track [m].

    Args:
        window: (S, A, n, 2) at 0.1 s with n ≥ 29 [m].
    """
    n = window.shape[2]
    if n < TRACK_WINDOW_STEPS:  # a static shape: resolved when the graph is traced
        raise ValueError(f"window: {n} positions, the track estimate needs at least "
                         f"{TRACK_WINDOW_STEPS} (2.8 s at 0.1 s)")
    return window[:, :, n - TRACK_WINDOW_STEPS::SIM_STEPS_PER_ANNOTATION]


def track_statistics(track: Tensor) -> Tensor:
    """(S, A, 6) rotation-invariant statistics of each 0.4 s track (S, A, 8, 2) [m]:

    0. mean step speed  mean|d| / 0.4 s [m/s];
    1. roughness        mean|Δd| / (mean|d| + ε): noise or manoeuvres relative to motion;
    2. straightness     |Σ d| / (Σ|d| + ε) ∈ [0, 1];
    3. recent ratio     |d_6| / (mean|d| + ε): the last step against the mean;
    4. noise signature  Σ Δd_k·Δd_(k+1) / (Σ|Δd_k|² + ε²): about −½ for white position noise,
       ≥ 0 for a real turn or speed change;
    5. recent mean      |d_4 + d_5 + d_6| / 3 / (mean|d| + ε): the last 1.2 s's speed against
       the whole track's (below 1 for a walker slowing down).
    """
    d = track[:, :, 1:] - track[:, :, :-1]  # (S, A, 7, 2) displacements
    dd = d[:, :, 1:] - d[:, :, :-1]  # (S, A, 6, 2) second differences
    step = torch.linalg.vector_norm(d, dim=-1)  # (S, A, 7)
    mean_step = step.mean(dim=-1)
    scale = mean_step + _STEP_FLOOR_M
    roughness = torch.linalg.vector_norm(dd, dim=-1).mean(dim=-1) / scale
    straightness = torch.linalg.vector_norm(d.sum(dim=2), dim=-1) / (step.sum(dim=-1)
                                                                      + _STEP_FLOOR_M)
    recent = step[:, :, -1] / scale
    lagged = (dd[:, :, 1:] * dd[:, :, :-1]).sum(dim=(-1, -2))
    energy = (dd * dd).sum(dim=(-1, -2))
    signature = lagged / (energy + _STEP_FLOOR_M**2)
    recent_mean = torch.linalg.vector_norm(d[:, :, -3:].sum(dim=2), dim=-1) / 3.0 / scale
    return torch.stack([mean_step / ANNOTATION_STEP_S, roughness, straightness, recent,
                        signature, recent_mean], dim=-1)


class TrackKinematics(nn.Module):
    """The estimator: statistics → tanh hidden layer → displacement weights, start-position
    weights, speed gain and desired-speed factor (see the module docstring)."""

    def __init__(self, hidden: int = 16) -> None:
        super().__init__()
        n_steps = TRACK_ANNOTATIONS - 1  # displacements of the track
        self.hidden = nn.Linear(N_STATISTICS, hidden)
        # Heads start at zero weight, so the initial estimate is the biases' alone: cv3.
        self.velocity_logits = nn.Linear(hidden, n_steps)
        self.position_weights = nn.Linear(hidden, n_steps)
        self.gains = nn.Linear(hidden, 2)
        for head in (self.velocity_logits, self.position_weights, self.gains):
            nn.init.zeros_(head.weight)
            nn.init.zeros_(head.bias)
        with torch.no_grad():
            # log-weights: the last three displacements equal, the others e⁻⁶ of them.
            self.velocity_logits.bias[:-3] = -6.0

    def forward(self, window: Tensor) -> Kinematics:
        """The estimate from each agent's window (S, A, n ≥ 29, 2) at 0.1 s [m]."""
        track = annotated_track(window)
        statistics = track_statistics(track)
        h = torch.tanh(self.hidden(statistics))
        d = track[:, :, 1:] - track[:, :, :-1]  # (S, A, 7, 2)
        weights = torch.softmax(self.velocity_logits(h), dim=-1)  # (S, A, 7), sum 1
        gains = 2.0 * torch.sigmoid(self.gains(h))  # (S, A, 2) in (0, 2), 1 at init
        # v̂ = g Σ_k w_k d_k / 0.4 s
        velocity = (gains[..., :1] * (weights.unsqueeze(-1) * d).sum(dim=2)) / ANNOTATION_STEP_S
        # p̂ = p_7 + Σ_k u_k (p_k − p_7), k = 0..6
        now = track[:, :, -1]
        u = self.position_weights(h)  # (S, A, 7)
        position = now + (u.unsqueeze(-1) * (track[:, :, :-1] - now.unsqueeze(2))).sum(dim=2)
        # v⁰ = q |v̂|
        desired_speed = gains[..., 1] * torch.linalg.vector_norm(velocity, dim=-1)
        return Kinematics(position, velocity, desired_speed)
