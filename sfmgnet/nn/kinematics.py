"""How fast and where each walker is now, estimated from its whole observed track.

The real-data model's rollout starts from this estimate and, with every force at zero, is
constant velocity from it: a kinematic extrapolation is the floor the forces build on.

The track is the window's positions every 0.4 s (the annotation step), eight of them: the
2.8 s the protocol observes. Some recordings are annotated noisily (there an average over many
displacements wins), others smoothly (there the last displacement wins). Which one a scene is
shows in its tracks' second differences Δd_k = p_(k+2) − 2 p_(k+1) + p_k: white position noise
of variance σ² makes neighbouring ones anti-correlated (E[Δd_k·Δd_(k+1)] = −4σ² per axis,
E[|Δd_k|²] = 6σ² + q, with q the variance of the true velocity changes), while a smooth real
manoeuvre makes them positively correlated. So the estimate is a Kalman filter of the
constant-velocity model (position noise σ², velocity random walk q per 0.4 s step) whose noise
ratio λ = σ²/q is measured from the scene itself:

- ρ = mean(Δd_k·Δd_(k+1)) / mean(|Δd_k|²), pooled over every agent of the scene (one track's
  six second differences are too few) and over the sums ``noise_history`` of tracks the caller
  saw before (a session's earlier snapshots: one person alone gets the scene's estimate;
  zeros for none), and λ̂ = max(−ρ, 0)/4 / (1 + 3ρ/2), the moment estimate under white
  velocity changes; ρ ≥ 0 (a smooth scene) gives λ̂ = 0, the last displacement;
- λ = min(κ λ̂ + λ₀, λ_max) with κ and λ₀ learned: real velocity changes are themselves
  correlated, which biases λ̂ low by a factor that the training scenes calibrate;
- the filter, started exactly from the first two annotations, gives the position p̂ and the
  velocity v̂ at "now"; the desired speed is v⁰ = q_v |v̂| with a learned factor q_v ∈ (0, 2).

The scene's own two sums (:func:`second_difference_sums`) are an output of the exported graph,
so a caller that keeps them pools exactly what the graph computes (no second copy of the
formula). A scene with no usable second differences (everyone padded, still or exactly
straight) gets λ = λ₀.
Everything is dot products of the track's own vectors, so the estimate rotates and mirrors with
the scene, and it is torch only (ONNX-exportable: no Python branching on values). Padded agents
(zero windows) and the constant-velocity extrapolation before a short track's first
annotation add nothing to the pooled sums.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import torch
from torch import Tensor, nn

from sfmgnet.contract import ANNOTATION_STEP_S, OBSERVED_STEPS, SIM_STEPS_PER_ANNOTATION
from sfmgnet.nn.modules import softplus, softplus_inverse

#: Observed annotations the estimate reads (the protocol's 8 observed steps, 2.8 s).
TRACK_ANNOTATIONS: Final = OBSERVED_STEPS
#: Window length at 0.1 s that covers them: 7 × 4 + 1 = 29 positions (2.8 s).
TRACK_WINDOW_STEPS: Final = (TRACK_ANNOTATIONS - 1) * SIM_STEPS_PER_ANNOTATION + 1
#: Initial calibration of the measured noise ratio: κ (dimensionless).
INITIAL_NOISE_GAIN: Final = 6.0
#: Initial floor of the noise ratio λ₀ (dimensionless: σ² over q).
INITIAL_NOISE_FLOOR: Final = 0.01
#: The largest noise ratio the filter uses (λ = 50 is a near least-squares line over 2.8 s).
MAX_NOISE_RATIO: Final = 50.0
#: Lag-1 products per lag-0 term of one track's six second differences.
_LAG_TERMS: Final = (TRACK_ANNOTATIONS - 2) / (TRACK_ANNOTATIONS - 3)
#: Keeps 1 + 3ρ/2 positive as ρ approaches −2/3 (pure noise).
_RATIO_EPS: Final = 1e-3
#: Added to a scene's Σ|Δd_k|² [m²]: second differences far below a centimetre carry no
#: information (a scene of exact straight tracks has ρ ≈ 0, not a ratio of rounding errors,
#: which differ between torch and ONNX Runtime), and a scene of real walkers sums to 10⁻² m²
#: or more.
SECOND_DIFFERENCE_FLOOR_M2: Final = 1e-4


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


def second_difference_sums(track: Tensor) -> Tensor:
    """(S, 2): Σ|Δd_k|² and Σ Δd_k·Δd_(k+1) [m²] over the second differences of every track of
    each scene (S, A, 8, 2) [m] (padded agents and a short track's constant-velocity start add
    nothing)."""
    d = track[:, :, 1:] - track[:, :, :-1]
    dd = d[:, :, 1:] - d[:, :, :-1]  # (S, A, 6, 2)
    lag0 = (dd * dd).sum(dim=(1, 2, 3))
    lag1 = (dd[:, :, 1:] * dd[:, :, :-1]).sum(dim=(1, 2, 3))
    return torch.stack([lag0, lag1], dim=-1)


def second_difference_correlation(track: Tensor, noise_history: Tensor | None = None
                                  ) -> Tensor:
    """(S,) ρ: lag-1 over lag-0 mean products of the second differences of every track of a
    scene (S, A, 8, 2) [m], pooled over its agents and ``noise_history`` (S, 2), sums of
    :func:`second_difference_sums` of other 8-annotation tracks [m²] (None: none); about 0
    where they are all far below a centimetre (``SECOND_DIFFERENCE_FLOOR_M2``)."""
    sums = second_difference_sums(track)
    if noise_history is not None:
        sums = sums + noise_history
    return _LAG_TERMS * sums[:, 1] / (sums[:, 0] + SECOND_DIFFERENCE_FLOOR_M2)


def measured_noise_ratio(correlation: Tensor) -> Tensor:
    """λ̂ = σ²/q from ρ under white velocity changes: max(−ρ, 0)/4 / (1 + 3ρ/2), 0 for ρ ≥ 0."""
    noise = torch.clamp(-correlation, min=0.0) / 4.0
    motion = torch.clamp(1.0 + 1.5 * correlation, min=_RATIO_EPS)
    return noise / motion


def kalman_estimate(track: Tensor, noise_ratio: Tensor) -> tuple[Tensor, Tensor]:
    """Filtered position [m] and displacement per 0.4 s step [m] at the last annotation.

    The constant-velocity model x_(k+1) = x_k + v_k, v_(k+1) = v_k + w_k (var w = 1 per
    axis), observed as p_k = x_k + n_k (var n = λ), started exactly from p_0 and p_1.

    Args:
        track: (S, A, 8, 2) [m]; noise_ratio: (S,) λ ≥ 0.

    Returns:
        (p̂ (S, A, 2), v̂ (S, A, 2)).
    """
    r = noise_ratio[:, None, None]  # (S, 1, 1): one ratio per scene, both axes
    x = track[:, :, 1]
    v = track[:, :, 1] - track[:, :, 0]
    p00, p01, p11 = r, r, 2.0 * r + 1.0
    for k in range(2, track.shape[2]):
        x = x + v
        p00, p01, p11 = p00 + 2.0 * p01 + p11, p01 + p11, p11 + 1.0
        innovation = track[:, :, k] - x
        gain_x, gain_v = p00 / (p00 + r), p01 / (p00 + r)
        x = x + gain_x * innovation
        v = v + gain_v * innovation
        p00, p01, p11 = (1.0 - gain_x) * p00, (1.0 - gain_x) * p01, p11 - gain_v * p01
    return x, v


class NoiseAdaptiveKinematics(nn.Module):
    """The estimator (see the module docstring): κ = softplus, λ₀ = softplus, q_v = 2 σ of
    three learned scalars, initially κ = 6, λ₀ = 0.01, q_v = 1. Each is a 1-element tensor,
    not a 0-dim one: the ONNX exporter computes arithmetic on 0-dim tensors in float32."""

    def __init__(self) -> None:
        super().__init__()
        self.noise_gain = nn.Parameter(torch.full((1,), softplus_inverse(INITIAL_NOISE_GAIN)))
        self.noise_floor = nn.Parameter(torch.full((1,), softplus_inverse(INITIAL_NOISE_FLOOR)))
        self.desired_speed_factor = nn.Parameter(torch.zeros(1))

    def noise_ratio(self, track: Tensor, noise_history: Tensor | None = None) -> Tensor:
        """(S,) λ the filter uses for each scene of tracks (S, A, 8, 2) [m], pooled with the
        second-difference sums ``noise_history`` (S, 2) [m²] of tracks seen before (None:
        none)."""
        measured = measured_noise_ratio(second_difference_correlation(track, noise_history))
        ratio = (softplus(self.noise_gain) * measured
                 + softplus(self.noise_floor))
        return torch.clamp(ratio, max=MAX_NOISE_RATIO)

    def noise_estimate(self, window: Tensor, noise_history: Tensor) -> tuple[Tensor, Tensor]:
        """What a caller keeps and reads of the noise statistic, from each agent's window
        (S, A, n ≥ 29, 2) [m]: the scene's own second-difference sums (S, 2) [m²], to pool
        into the ``noise_history`` of later scenes, and the ratio λ (S,) the filter used with
        ``noise_history`` (S, 2) [m²]."""
        track = annotated_track(window)
        return second_difference_sums(track), self.noise_ratio(track, noise_history)

    def constants(self) -> dict[str, float]:
        """The learned constants of the estimate."""
        return {"noise_gain": float(softplus(self.noise_gain.detach())),
                "noise_floor": float(softplus(self.noise_floor.detach())),
                "desired_speed_factor": float(2.0 * torch.sigmoid(
                    self.desired_speed_factor.detach()))}

    def forward(self, window: Tensor, noise_history: Tensor | None = None) -> Kinematics:
        """The estimate from each agent's window (S, A, n ≥ 29, 2) at 0.1 s [m], the noise
        ratio pooled with ``noise_history`` (S, 2) [m²] (None: the scene's own tracks alone)."""
        track = annotated_track(window)
        position, step = kalman_estimate(track, self.noise_ratio(track, noise_history))
        velocity = step / ANNOTATION_STEP_S
        desired_speed = (2.0 * torch.sigmoid(self.desired_speed_factor)
                         * torch.linalg.vector_norm(velocity, dim=-1))
        return Kinematics(position, velocity, desired_speed)
