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
- obstacle: the synthetic-trained net2 (Eq. 12) times a learned strength g ≥ 0 (initially
  0.1), read as Eq. 3 reads: its radial profile U(d) = net2(d, η = e_y) · e_y, times η_αB, so
  the force points away from the obstacle in any frame (the scene's rotation or mirror image
  gets the rotated or mirrored forecast); it acts only on a walker heading towards the
  obstacle, scaled by the cosine of the approach max(−v̂·η_αB, 0): people walk along walls at
  the distance they chose, and a force that pushes them away from it is an error;
- pedestrian (net3): :class:`~sfmgnet.nn.interactions.AnticipatoryPedestrianModule`, a
  repulsion along each pair's separation at their closest approach, fading with its distance
  and with the time until it, for pairs that close in;
- group (net4): :class:`~sfmgnet.nn.interactions.GroupFormationModule`, members keeping the
  formation they walk in now;
- the obstacle and pedestrian forces act on a walker in proportion to
  v⁰² / (v⁰² + v_g²), v_g learned: people who stand still chose where they stand, next to a
  wall or to others, and are not pushed (a standing walker's v⁰ is near 0);
- recombination: the total acceleration is the sum of the four forces (Eq. 10 itself), so the
  four reported forces add up to the total exactly: each one is its contribution.

The speed clamp is learned too: (1 + softplus(c)) × max(|v̂|, v⁰), initially 1.3×.

A force that does not earn its place (its removal lowers the training scenes' validation loss,
see ``sfmgnet.train.calibrate.choose_forces``) is switched off in the weights themselves
(``force_enabled``), so it is exactly zero in every prediction of the shipped model; a loaded
model (:meth:`CalibratedSFMGNet.prune_switched_off`) does not compute it at all, so it is not
in the exported graph either.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import torch
from torch import Tensor, nn

from sfmgnet.config import SFMGParams
from sfmgnet.nn.features import AgentFeatures
from sfmgnet.nn.interactions import AnticipatoryPedestrianModule, GroupFormationModule
from sfmgnet.nn.kinematics import TRACK_WINDOW_STEPS, NoiseAdaptiveKinematics
from sfmgnet.nn.modules import MODULES, SFMGNet, softplus, softplus_inverse
from sfmgnet.physics.geometry import unit_and_norm
from sfmgnet.physics.integrate import State
from sfmgnet.physics.planar import PlanarVector
from sfmgnet.physics.rollout import RolloutStart

#: The architecture name weights files and cards carry.
ARCHITECTURE: Final = "calibrated"
#: Initial strength of the obstacle force (dimensionless, times net2's profile).
INITIAL_STRENGTH: Final = 0.1
#: Initial goal relaxation rate 1/τ [1/s] (τ = 5 s: a weak pull towards v⁰ e_α).
INITIAL_GOAL_RATE_PER_S: Final = 0.2
#: Initial margin of the speed clamp over the estimated speed (the simulator's 1.3×).
INITIAL_CLAMP_MARGIN: Final = 0.3
#: Initial speed v_g [m/s] at which the obstacle and pedestrian forces act at half strength:
#: a walker at 1.3 m/s feels 95% of them, one standing (v⁰ < 0.1 m/s) under 10%.
INITIAL_STANDING_SPEED_MPS: Final = 0.3
#: Floor under a speed when taking a heading [m/s].
_MIN_SPEED_MPS: Final = 1e-6


class CalibratedContext(NamedTuple):
    """What the rollout of the calibrated model carries from its start (computed once).

    Attributes:
        desired_speed: (S, A) v⁰ [m/s].
        position: (S, A, 2) where each agent is now, the estimate p̂ [m].
        velocity: (S, A, 2) its estimated velocity now v̂ [m/s] (the formation's reference).
    """

    desired_speed: Tensor
    position: Tensor
    velocity: Tensor


class CalibratedSFMGNet(nn.Module):
    """The real-data model (see the module docstring).

    ``rollout_forces`` returns (S, A, 5, 2): goal, obstacle, pedestrian, group and total
    [m/s²] (``contract.PREDICTED_FORCES`` order), the total their exact sum; zero for padded
    agents and switched-off modules.
    """

    architecture: Final = ARCHITECTURE
    #: Window positions at 0.1 s the model reads (2.8 s: the whole observed track).
    window_steps: Final = TRACK_WINDOW_STEPS
    #: θ and the centroid features are not read (net4 here is the formation).
    reads_group_geometry: Final = False

    def __init__(self, synthetic: SFMGNet | None = None) -> None:
        super().__init__()
        synthetic = synthetic if synthetic is not None else SFMGNet()
        self.kinematics = NoiseAdaptiveKinematics()
        self.obstacle = synthetic.obstacle
        self.pedestrian = AnticipatoryPedestrianModule()
        self.group = GroupFormationModule()
        # 1-element, not 0-dim: the ONNX exporter computes 0-dim arithmetic in float32.
        self.goal_rate = nn.Parameter(torch.full((1,), softplus_inverse(INITIAL_GOAL_RATE_PER_S)))
        self.strength = nn.Parameter(torch.full((1,), softplus_inverse(INITIAL_STRENGTH)))
        self.clamp_margin = nn.Parameter(torch.full((1,), softplus_inverse(INITIAL_CLAMP_MARGIN)))
        self.standing_speed = nn.Parameter(torch.full(
            (1,), softplus_inverse(INITIAL_STANDING_SPEED_MPS)))
        #: 1/0 per force (goal, obstacle, pedestrian, group): what validation kept.
        self.register_buffer("force_enabled", torch.ones(len(MODULES)))
        #: Forces not computed at all (a Python set, fixed when a graph is traced): those
        #: ``force_enabled`` had off when :meth:`prune_switched_off` last read it.
        self.pruned: frozenset[str] = frozenset()

    def prune_switched_off(self) -> CalibratedSFMGNet:
        """Stop computing the forces ``force_enabled`` switches off (they stay exactly zero):
        what ``load_network`` does, so they are not in an exported graph. Returns self."""
        self.pruned = frozenset(name for name, on in zip(MODULES, self.force_enabled.tolist(),
                                                         strict=True) if on == 0.0)
        return self

    def constants(self) -> dict[str, float]:
        """The learned physical constants, in their units."""
        return {
            "tau_s": float(1.0 / softplus(self.goal_rate.detach())),
            **{f"{name}_enabled": float(on) for name, on in zip(MODULES, self.force_enabled,
                                                                strict=True)},
            "obstacle_strength": float(softplus(self.strength.detach())),
            **self.pedestrian.constants(),
            **self.group.constants(),
            "standing_speed_mps": float(softplus(self.standing_speed.detach())),
            "max_speed_factor": float(1.0 + softplus(self.clamp_margin.detach())),
            **self.kinematics.constants(),
        }

    def noise_estimate(self, window: Tensor, noise_history: Tensor) -> tuple[Tensor, Tensor]:
        """The scene's second-difference sums (S, 2) [m²] and the noise ratio λ (S,) its start
        uses (:meth:`NoiseAdaptiveKinematics.noise_estimate`)."""
        return self.kinematics.noise_estimate(window, noise_history)

    def radial_obstacle(self, f: AgentFeatures) -> Tensor:
        """(S, A, 2) net2's force along η_αB: U(d) η_αB with U(d) = net2(d, e_y) · e_y [m/s²]
        (zero where there is no obstacle)."""
        return self.obstacle.radial_profile(f.obstacle_distance, f.has_obstacle) * (
            f.obstacle_direction)

    def start(self, window: Tensor, dt_s: float, params: SFMGParams,
              noise_history: Tensor | None = None) -> RolloutStart:
        """The estimated state of every agent from its window (S, A, 29, 2) [m], the noise
        ratio pooled with ``noise_history`` (S, 2) [m²] (None: none); the context
        (:class:`CalibratedContext`) carries v⁰ and the estimate itself."""
        estimate = self.kinematics(window, noise_history)
        speed = torch.linalg.vector_norm(estimate.velocity, dim=-1)
        max_speed = (1.0 + softplus(self.clamp_margin)) * torch.maximum(
            speed, estimate.desired_speed)
        return RolloutStart(State(estimate.position, estimate.velocity), max_speed,
                            CalibratedContext(estimate.desired_speed, estimate.position,
                                              estimate.velocity))

    def obstacle_force(self, f: AgentFeatures, state: State) -> Tensor:
        """(S, A, 2) g U(d) η_αB max(−v̂·η_αB, 0) [m/s²]: net2's repulsion on a walker heading
        towards the obstacle, by the cosine of its approach."""
        heading, _ = unit_and_norm(state.vel, _MIN_SPEED_MPS)
        approach = torch.relu(-(heading * f.obstacle_direction).sum(-1, keepdim=True))
        return softplus(self.strength) * approach * self.radial_obstacle(f)

    def pedestrian_force(self, f: AgentFeatures, state: State) -> Tensor:
        """(S, A, 2) net3 over each agent's neighbour slots, from the rollout's own positions
        and velocities [m/s²] (computed on components, see
        :class:`~sfmgnet.physics.planar.PlanarVector`)."""
        n_scenes, n_agents, n_slots = f.neighbour_index.shape
        velocity = PlanarVector.of(state.vel)
        index = f.neighbour_index.reshape(n_scenes, n_agents * n_slots)

        def of_neighbours(component: Tensor) -> Tensor:  # v_β of each slot (S, A, K)
            return torch.gather(component, 1, index).reshape(n_scenes, n_agents, n_slots)

        direction = PlanarVector.of(f.neighbour_direction)
        offset = PlanarVector(direction.x * f.neighbour_distance,  # x_α − x_β
                              direction.y * f.neighbour_distance)
        relative = PlanarVector(velocity.x.unsqueeze(2) - of_neighbours(velocity.x),
                                velocity.y.unsqueeze(2) - of_neighbours(velocity.y))
        return self.pedestrian.planar_forward(offset, relative, f.neighbour_valid,
                                              velocity).stacked()

    def rollout_forces(self, f: AgentFeatures, module_mask: Tensor, state: State,
                       context: CalibratedContext | None) -> Tensor:
        """(S, A, 5, 2) forces on every agent in ``state``, with features ``f`` [m/s²]."""
        if not isinstance(context, CalibratedContext):
            raise ValueError("context: the calibrated model needs its rollout context")
        # f⁰ = (v⁰ e_α − v) / τ  (Eq. 2)
        goal = softplus(self.goal_rate) * (context.desired_speed.unsqueeze(-1)
                                           * f.goal_direction - state.vel)
        zero = torch.zeros_like(goal)
        # v⁰² / (v⁰² + v_g²): who stands still is not pushed
        v0_sq = context.desired_speed.unsqueeze(-1) ** 2
        walking = v0_sq / (v0_sq + softplus(self.standing_speed) ** 2)
        obstacle = zero if "obstacle" in self.pruned else walking * self.obstacle_force(f, state)
        pedestrian = (zero if "pedestrian" in self.pruned
                      else walking * self.pedestrian_force(f, state))
        group = zero if "group" in self.pruned else self.group(
            f.others_weights, state.pos - context.position, state.vel - context.velocity,
            f.in_group)
        stacked = torch.stack([goal, obstacle, pedestrian, group], dim=2)
        enabled = module_mask.to(stacked.dtype) * self.force_enabled.to(stacked.dtype)
        stacked = stacked * enabled[:, None]
        stacked = torch.where(f.agent_mask[..., None, None], stacked, 0.0)
        # dv/dt = Σ of the four forces (Eq. 10): added one by one (see SFMGNet.forward).
        total = stacked[:, :, 0]
        for k in range(1, len(MODULES)):
            total = total + stacked[:, :, k]
        return torch.cat([stacked, total.unsqueeze(2)], dim=2)
