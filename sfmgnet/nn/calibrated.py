"""SFMGNet calibrated on real tracks: the product's default model.

The paper's model (:class:`~sfmgnet.nn.modules.SFMGNet`, trained on synthetic crowds only) is
worse than constant velocity on real scenes: its goal module relaxes every walker towards the
0.9 s window's mean speed within τ = 0.5 s, and its interaction forces are the simulator's,
which real walkers do not feel at that strength. This model keeps the physics and the four
named forces but is structured so that real data calibrates it from a kinematic floor:

- the rollout starts from :class:`~sfmgnet.nn.kinematics.NoiseAdaptiveKinematics`' estimate
  of each walker's position and velocity from the whole observed track (2.8 s): a Kalman
  filter whose noise ratio is measured from the scene's own tracks, so a noisily annotated
  recording is smoothed and a smoothly annotated one is not; with every force at zero the
  rollout is constant velocity from that estimate;
- goal (Eq. 2): f⁰ = (v⁰ e_α − v) / τ with v the rollout's own velocity, v⁰ the estimated
  desired speed and τ learned (initially 5 s, so the force starts weak);
- obstacle, pedestrian and group: the synthetic-trained net2, net3 and net4 (Eqs. 12–14), each
  scaled by a learned strength g ≥ 0 that starts at 0.1, so each force starts near zero and
  earns its place on the training scenes. net2 is the paper's form, a layer on the vector η_αB,
  so what it learned in the axis-aligned synthetic corridors depends on the world's axes; here
  it is read as Eq. 3 reads: its radial profile U(d) = net2(d, η = e_y) · e_y, times η_αB, so the
  force points away from the obstacle in any frame (the scene's rotation or mirror image gets
  the rotated or mirrored forecast);
- recombination: the total acceleration is the sum of the four forces (Eq. 10 itself), so the
  four reported forces add up to the total exactly: each one is its contribution.

The speed clamp is learned too: (1 + softplus(c)) × max(|v̂|, v⁰), initially 1.3×.

A force that does not earn its place (its removal lowers the training scenes' validation loss,
see ``sfmgnet.train.calibrate.choose_forces``) is switched off in the weights themselves
(``force_enabled``), so it is exactly zero in every prediction of the shipped model.
"""

from __future__ import annotations

from typing import Final

import torch
from torch import Tensor, nn

from sfmgnet.config import SFMGParams
from sfmgnet.nn.features import AgentFeatures
from sfmgnet.nn.kinematics import TRACK_WINDOW_STEPS, NoiseAdaptiveKinematics
from sfmgnet.nn.modules import MODULES, SFMGNet, softplus, softplus_inverse
from sfmgnet.physics.integrate import State
from sfmgnet.physics.rollout import RolloutStart

#: The architecture name weights files and cards carry.
ARCHITECTURE: Final = "calibrated"
#: Initial strengths of the obstacle, pedestrian and group forces (dimensionless).
INITIAL_STRENGTH: Final = 0.1
#: Initial goal relaxation rate 1/τ [1/s] (τ = 5 s: a weak pull towards v⁰ e_α).
INITIAL_GOAL_RATE_PER_S: Final = 0.2
#: Initial margin of the speed clamp over the estimated speed (the simulator's 1.3×).
INITIAL_CLAMP_MARGIN: Final = 0.3


class CalibratedSFMGNet(nn.Module):
    """The real-data model (see the module docstring).

    ``rollout_forces`` returns (S, A, 5, 2): goal, obstacle, pedestrian, group and total
    [m/s²] (``contract.PREDICTED_FORCES`` order), the total their exact sum; zero for padded
    agents and switched-off modules.
    """

    architecture: Final = ARCHITECTURE
    #: Window positions at 0.1 s the model reads (2.8 s: the whole observed track).
    window_steps: Final = TRACK_WINDOW_STEPS

    def __init__(self, synthetic: SFMGNet | None = None) -> None:
        super().__init__()
        synthetic = synthetic if synthetic is not None else SFMGNet()
        self.kinematics = NoiseAdaptiveKinematics()
        self.obstacle = synthetic.obstacle
        self.pedestrian = synthetic.pedestrian
        self.group = synthetic.group
        # 1-element, not 0-dim: the ONNX exporter computes 0-dim arithmetic in float32.
        self.goal_rate = nn.Parameter(torch.full((1,), softplus_inverse(INITIAL_GOAL_RATE_PER_S)))
        self.strength = nn.Parameter(torch.full((3,), softplus_inverse(INITIAL_STRENGTH)))
        self.clamp_margin = nn.Parameter(torch.full((1,), softplus_inverse(INITIAL_CLAMP_MARGIN)))
        #: 1/0 per force (goal, obstacle, pedestrian, group): what validation kept.
        self.register_buffer("force_enabled", torch.ones(len(MODULES)))

    def constants(self) -> dict[str, float]:
        """The learned physical constants, in their units."""
        strength = softplus(self.strength.detach())
        return {
            "tau_s": float(1.0 / softplus(self.goal_rate.detach())),
            **{f"{name}_enabled": float(on) for name, on in zip(MODULES, self.force_enabled,
                                                                strict=True)},
            **{f"{name}_strength": float(s) for name, s in zip(MODULES[1:], strength,
                                                               strict=True)},
            "max_speed_factor": float(1.0 + softplus(self.clamp_margin.detach())),
            **self.kinematics.constants(),
        }

    def radial_obstacle(self, f: AgentFeatures) -> Tensor:
        """(S, A, 2) net2's force along η_αB: U(d) η_αB with U(d) = net2(d, e_y) · e_y [m/s²]
        (zero where there is no obstacle)."""
        # e_y as a broadcast of η's own zeros and ones: no new input, any dtype.
        unit_y = torch.stack([torch.zeros_like(f.obstacle_distance),
                              torch.ones_like(f.obstacle_distance)], dim=-1)
        magnitude = self.obstacle(f._replace(obstacle_direction=unit_y))[..., 1:2]
        return magnitude * f.obstacle_direction

    def start(self, window: Tensor, dt_s: float, params: SFMGParams) -> RolloutStart:
        """The estimated state of every agent from its window (S, A, 29, 2) [m]; the context
        is each agent's desired speed v⁰ (S, A) [m/s]."""
        estimate = self.kinematics(window)
        speed = torch.linalg.vector_norm(estimate.velocity, dim=-1)
        max_speed = (1.0 + softplus(self.clamp_margin)) * torch.maximum(
            speed, estimate.desired_speed)
        return RolloutStart(State(estimate.position, estimate.velocity), max_speed,
                            estimate.desired_speed)

    def rollout_forces(self, f: AgentFeatures, module_mask: Tensor, state: State,
                       desired_speed: Tensor | None) -> Tensor:
        """(S, A, 5, 2) forces on every agent in ``state``, with features ``f`` [m/s²]."""
        if desired_speed is None:
            raise ValueError("desired_speed: the calibrated model needs its rollout context")
        # f⁰ = (v⁰ e_α − v) / τ  (Eq. 2)
        goal = softplus(self.goal_rate) * (desired_speed.unsqueeze(-1) * f.goal_direction
                                           - state.vel)
        strength = softplus(self.strength)
        stacked = torch.stack([goal, strength[0] * self.radial_obstacle(f),
                               strength[1] * self.pedestrian(f), strength[2] * self.group(f)],
                              dim=2)
        enabled = module_mask.to(stacked.dtype) * self.force_enabled.to(stacked.dtype)
        stacked = stacked * enabled[:, None]
        stacked = torch.where(f.agent_mask[..., None, None], stacked, 0.0)
        # dv/dt = Σ of the four forces (Eq. 10): added one by one (see SFMGNet.forward).
        total = stacked[:, :, 0]
        for k in range(1, len(MODULES)):
            total = total + stacked[:, :, k]
        return torch.cat([stacked, total.unsqueeze(2)], dim=2)
