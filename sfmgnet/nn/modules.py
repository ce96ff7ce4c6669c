"""SFMGNet's modules (paper section 4, Eqs. 11–15): one small network per force of Eq. 10.

Each module's structure follows its force's formula, so its output can be read as that force
[m/s²]; the recombination turns their sum into the total acceleration. A module that is
switched off (the ablations of Table 2), or whose input is missing (no obstacle, no neighbour,
no group), contributes exactly zero.

Deviations from the paper, where its equations cannot express the force they mimic:

- net2 and net3 take the distance through learnable decays exp(−r d) (r > 0 via softplus); the
  paper's e^{d/W_R} grows with distance.
- net3 and net4 are rotation-equivariant: their sub-networks compute magnitudes from scalars
  (distance, η·e, θ, the centroid gap) that multiply the force's own direction (η, V_desired,
  n(A, C)). Eq. 13–14's layers on vector inputs learned a frame-dependent map: the first
  trained net3 pushed a head-on neighbour 2 m away *towards* the walker at 1 m/s², and net4
  added a sideways pull to every group member (docs/experiments.md).
- net4's attraction sub-network receives the gap |C − x| − (N − 1)/2: without it the
  threshold of Eq. 9 cannot be represented.
- net3 has no bias anywhere and net4 none on its outputs, so an agent with no neighbour near,
  or no group, gets exactly zero from them.
"""

from __future__ import annotations

import math
from typing import Final

import torch
from torch import Tensor, nn

from sfmgnet.config import SFMGParams
from sfmgnet.contract import MODULE_NAMES
from sfmgnet.nn.features import NEIGHBOUR_SLOTS, WINDOW_STEPS, AgentFeatures
from sfmgnet.physics.integrate import State
from sfmgnet.physics.rollout import RolloutStart

#: Module order on the module-mask and force axes: goal (net1), obstacle (net2),
#: pedestrian (net3), group (net4).
MODULES: Final = MODULE_NAMES

#: Speed floor when normalising a speed profile [m/s].
_MIN_SPEED_MPS = 0.05


def sigmoid(x: Tensor) -> Tensor:
    """The logistic function as (1 + tanh(x / 2)) / 2: ONNX Runtime's double Sigmoid kernel
    takes twice as long an element as its Tanh (13 against 6 ns here), which made the three
    sigmoid layers 12% of a batched rollout. Bounded in [0, 1] with no overflow; in float32 it
    is exactly 0 (gradient too) below x ≈ −17, where the logistic is 4e-8."""
    return 0.5 * (1.0 + torch.tanh(0.5 * x))


def softplus(x: Tensor) -> Tensor:
    """log(1 + eˣ), written out: ONNX Runtime has no double Softplus kernel, and the exported
    graph runs in double (the rates it is used for stay far below exp's overflow). The 1 is a
    tensor of x's own dtype: with a Python 1.0 the exporter computed the sum of a 0-dim
    parameter in float32 (a Cast in the graph, 1e-7 of every learned constant)."""
    return torch.log(torch.exp(x) + torch.ones_like(x))


def softplus_inverse(value: float) -> float:
    """The x with softplus(x) = ``value`` > 0 (a parameter's initial value)."""
    return math.log(math.expm1(value))


class GoalModule(nn.Module):
    """net1, Eq. 11: f⁰ = sig(D W_vd) W_vds e_α − tanh(Δp W_vi) W_vis, then aggregated.

    A desired-speed sub-network on the speeds D(t) (sigmoid, rescaled; here on D(t) over its
    mean, times the mean, see ``forward``) times e_α, a velocity
    sub-network on the window Δp(t) (tanh, rescaled), and a linear aggregation of the two
    (which can learn (v⁰e − v)/τ).
    """

    def __init__(self, hidden: int = 32, window: int = WINDOW_STEPS) -> None:
        super().__init__()
        self.window = window
        self.speed_hidden = nn.Linear(window - 1, hidden)
        self.speed_out = nn.Linear(hidden, 1)
        self.velocity_hidden = nn.Linear(2 * window, hidden)
        self.velocity_out = nn.Linear(hidden, 2)
        self.aggregate = nn.Linear(4, 2)

    def forward(self, f: AgentFeatures) -> Tensor:
        # v⁰ = mean observed speed × a learned factor of the speed profile D(t) / mean: the
        # module is speed-scale equivariant, so the simulator's speed distribution is not
        # learned as a prior that pulls real walkers towards it.
        mean_speed = f.speeds.mean(dim=-1, keepdim=True)
        profile = f.speeds / mean_speed.clamp_min(_MIN_SPEED_MPS)
        desired_speed = mean_speed * self.speed_out(sigmoid(self.speed_hidden(profile)))
        desired_velocity = desired_speed * f.goal_direction
        # The velocity sub-network's first layer on Δp flattened over (step, x/y), written as
        # Δx W_x + Δy W_y: two plain matmuls, where a flatten would cost the exported graph
        # shape arithmetic and a batched-broadcast matmul one small GEMM per agent.
        weight = self.velocity_hidden.weight.t()  # (2n, H), rows step-major, x before y
        hidden = (torch.matmul(f.delta_p[..., 0], weight[0::2])
                  + torch.matmul(f.delta_p[..., 1], weight[1::2]) + self.velocity_hidden.bias)
        velocity = self.velocity_out(torch.tanh(hidden))
        return self.aggregate(torch.cat([desired_velocity, velocity], dim=-1))


class DistanceDecay(nn.Module):
    """exp(−r_j d) for ``width`` learnable rates r_j = softplus(ρ_j) > 0 [1/m]."""

    def __init__(self, width: int, initial_range_m: tuple[float, float] = (0.1, 2.0)) -> None:
        super().__init__()
        ranges = torch.logspace(torch.log10(torch.tensor(initial_range_m[0])),
                                torch.log10(torch.tensor(initial_range_m[1])), width)
        # softplus⁻¹(1 / range)
        self.rho = nn.Parameter(torch.log(torch.expm1(1.0 / ranges)))

    def forward(self, distance: Tensor) -> Tensor:
        return torch.exp(-softplus(self.rho) * distance.unsqueeze(-1))


class ObstacleModule(nn.Module):
    """net2, Eq. 12: a sigmoid layer on the decayed distance times η_αB, then rescaled."""

    def __init__(self, width: int = 16, hidden: int = 32) -> None:
        super().__init__()
        self.width = width
        self.decay = DistanceDecay(width)
        self.hidden = nn.Linear(2 * width, hidden)
        self.out = nn.Linear(hidden, 2)

    def _directional_terms(self, distance: Tensor) -> tuple[Tensor, Tensor]:
        """(S, A, H) each: the hidden layer's parts that multiply η_x and η_y. The layer on
        decay ⊗ η flattened over (width, x/y) is η_x (decay W_x) + η_y (decay W_y): two plain
        matmuls."""
        decay = self.decay(distance)  # (S, A, W)
        weight = self.hidden.weight.t()  # (2W, H), rows width-major, x before y
        return torch.matmul(decay, weight[0::2]), torch.matmul(decay, weight[1::2])

    def forward(self, f: AgentFeatures) -> Tensor:
        along_x, along_y = self._directional_terms(f.obstacle_distance)
        eta = f.obstacle_direction
        hidden = along_x * eta[..., 0:1] + along_y * eta[..., 1:2] + self.hidden.bias
        force = self.out(sigmoid(hidden))
        return torch.where(f.has_obstacle.unsqueeze(-1), force, 0.0)

    def radial_profile(self, distance: Tensor, found: Tensor) -> Tensor:
        """(S, A, 1) U(d) = net2(d, η = e_y) · e_y [m/s²], the force's component away from an
        obstacle at ``distance`` [m] (zero where not ``found``): :meth:`forward` with η = e_y,
        its η_x terms (exactly zero) and its x output left out."""
        _, along_y = self._directional_terms(distance)
        hidden = along_y + self.hidden.bias
        profile = nn.functional.linear(sigmoid(hidden), self.out.weight[1:2],
                                       self.out.bias[1:2])
        return torch.where(found.unsqueeze(-1), profile, 0.0)


class PedestrianModule(nn.Module):
    """net3_1..net3_9 (Eq. 13), one per neighbour slot ranked by distance, and the net3
    combiner. The nine instances are one batched set of weights (a batched matmul over the slot
    axis K), not nine separate layers.

    Each instance computes a magnitude from relu(W_A1 exp(−r₁ d)) + relu(W_A2 exp(−r₂ d) (η·e))
    and returns it times η, so the force lies along the line between the two walkers whatever
    the frame (Eq. 6's own form); the combiner adds the slots with one weight each. No layer
    has a bias: a neighbour far away exerts exactly zero.
    """

    def __init__(self, width: int = 8, hidden: int = 16, slots: int = NEIGHBOUR_SLOTS) -> None:
        super().__init__()
        self.slots = slots
        init_rate = torch.log(torch.expm1(1.0 / torch.logspace(-1, 0.3, width)))
        self.decay_1 = nn.Parameter(init_rate.expand(slots, -1).clone())
        self.decay_2 = nn.Parameter(init_rate.expand(slots, -1).clone())
        scale = (1.0 / width) ** 0.5
        self.w_1 = nn.Parameter(torch.randn(slots, width, hidden) * scale)
        self.w_2 = nn.Parameter(torch.randn(slots, width, hidden) * scale)
        self.w_out = nn.Parameter(torch.randn(slots, hidden) * (1.0 / hidden) ** 0.5)
        self.combine = nn.Parameter(torch.ones(slots))

    def _slot_magnitudes(self, f: AgentFeatures, weights_out: Tensor) -> Tensor:
        """(S, A, K): each slot's force magnitude along η, with output weights ``weights_out``
        (K, H).

        Laid out slot-major with the agents last, (K, ·, S·A): slot k's weights then act on
        one matrix of every agent (one GEMM per slot, where a (K, S, A, ·) layout cost one per
        slot and scene), the decays exp(−r d) are outer products r dᵀ (matmuls too), and every
        elementwise op runs along rows of S·A values (ONNX Runtime broadcast a (·, W) by
        (·, 1) product in runs of W, several times slower).
        """
        anisotropy = (f.neighbour_direction * f.goal_direction.unsqueeze(2)).sum(-1)  # η·e
        slot_major = f.neighbour_distance.permute(2, 0, 1)  # (K, S, A)
        distance = slot_major.reshape(self.slots, 1, -1)  # (K, 1, S·A)
        anisotropy = anisotropy.permute(2, 0, 1).reshape(self.slots, 1, -1)
        decay_1 = torch.exp(torch.matmul(-softplus(self.decay_1).unsqueeze(-1), distance))
        decay_2 = torch.exp(torch.matmul(-softplus(self.decay_2).unsqueeze(-1), distance))
        h = (torch.relu(torch.matmul(self.w_1.transpose(1, 2), decay_1))
             + torch.relu(torch.matmul(self.w_2.transpose(1, 2), decay_2 * anisotropy)))
        magnitude = torch.matmul(weights_out.unsqueeze(1), h)  # (K, 1, S·A)
        return magnitude.reshape_as(slot_major).permute(1, 2, 0)

    def per_neighbour(self, f: AgentFeatures) -> Tensor:
        """(S, A, K, 2): the force each neighbour slot exerts. An empty slot's η is zero (see
        ``neighbour_slots``), so its force is exactly zero."""
        return self._slot_magnitudes(f, self.w_out).unsqueeze(-1) * f.neighbour_direction

    def combined(self, per_neighbour: Tensor) -> Tensor:
        """The net3 combiner: Σ_k c_k f_k with one weight c_k per slot (no bias)."""
        return (per_neighbour * self.combine[:, None]).sum(dim=2)

    def forward(self, f: AgentFeatures) -> Tensor:
        # Σ_k c_k m_k η_k, with c_k folded into the output weights.
        magnitude = self._slot_magnitudes(f, self.w_out * self.combine[:, None])
        return (magnitude.unsqueeze(-1) * f.neighbour_direction).sum(dim=2)


class GroupModule(nn.Module):
    """net4, Eq. 14: g(θ) V_desired + a(gap) n(A, C).

    The gaze part scales V_desired by a bias-free relu network of θ (zero when the group is in
    view), the attraction part scales the unit vector to the centroid by a sigmoid network of
    the gap |C − x| − (N − 1)/2 (Eq. 9's threshold), so each part points along its own vector
    as Eqs. 8–9 do, in any frame.
    """

    def __init__(self, hidden: int = 16) -> None:
        super().__init__()
        self.gaze_in = nn.Linear(1, hidden, bias=False)
        self.gaze_out = nn.Linear(hidden, 1, bias=False)
        self.attraction_in = nn.Linear(1, hidden)
        self.attraction_out = nn.Linear(hidden, 1, bias=False)

    def forward(self, f: AgentFeatures) -> Tensor:
        gaze = self.gaze_out(torch.relu(self.gaze_in(f.group_theta.unsqueeze(-1))))
        attraction = self.attraction_out(sigmoid(self.attraction_in(
            f.centroid_gap.unsqueeze(-1))))
        force = gaze * f.desired_velocity + attraction * f.centroid_direction
        return torch.where(f.in_group.unsqueeze(-1), force, 0.0)


class Recombination(nn.Module):
    """Eq. 15: dv/dt = relu((f⁰ + Σf_αβ + f_αB + f_group) W_IF) W_FF."""

    def __init__(self, hidden: int = 32) -> None:
        super().__init__()
        self.hidden = nn.Linear(2, hidden)
        self.out = nn.Linear(hidden, 2)

    def forward(self, force_sum: Tensor) -> Tensor:
        return self.out(torch.relu(self.hidden(force_sum)))


class SFMGNet(nn.Module):
    """The four modules and the recombination.

    ``forward`` returns (S, A, 5, 2): goal, obstacle, pedestrian, group and total [m/s²]
    (``contract.PREDICTED_FORCES`` order), zero for padded agents and switched-off modules.
    The total is the recombination (Eq. 15) of the four, not their sum.
    """

    #: The architecture name weights files and cards carry (the paper's, synthetic-trained).
    architecture: Final = "synthetic"
    #: Window positions at 0.1 s the model reads (0.9 s).
    window_steps: Final = WINDOW_STEPS
    #: net4 reads θ and the group centroid.
    reads_group_geometry: Final = True

    def __init__(self) -> None:
        super().__init__()
        self.goal = GoalModule()
        self.obstacle = ObstacleModule()
        self.pedestrian = PedestrianModule()
        self.group = GroupModule()
        self.recombination = Recombination()

    def forces(self, f: AgentFeatures, module_mask: Tensor) -> Tensor:
        """(S, A, 4, 2) module outputs, each multiplied by its entry of ``module_mask`` (4,)."""
        stacked = torch.stack([self.goal(f), self.obstacle(f), self.pedestrian(f),
                               self.group(f)], dim=2)
        stacked = stacked * module_mask.to(stacked.dtype)[:, None]
        return torch.where(f.agent_mask[..., None, None], stacked, 0.0)

    def start(self, window: Tensor, dt_s: float, params: SFMGParams,
              noise_history: Tensor | None = None) -> RolloutStart:
        """The rollout's start: the window's last position and displacement over ``dt_s``, the
        speed clamped at ``params.max_speed_factor`` × the window's mean speed (the
        simulator's 1.3 v⁰, with v⁰ read from the observed motion; ``noise_history`` is not
        read: no noise statistic)."""
        velocity = (window[:, :, -1] - window[:, :, -2]) / dt_s
        mean_speed = torch.linalg.vector_norm(window[:, :, 1:] - window[:, :, :-1],
                                              dim=-1).mean(dim=-1) / dt_s
        return RolloutStart(State(window[:, :, -1], velocity),
                            params.max_speed_factor * mean_speed, None)

    def noise_estimate(self, window: Tensor, noise_history: Tensor) -> tuple[Tensor, Tensor]:
        """Zeros (S, 2) and (S,): the paper's start reads no noise statistic (computed from
        ``noise_history``'s shape, so the exported graph keeps that input)."""
        zeros = torch.zeros_like(noise_history)
        return zeros, zeros[:, 0]

    def rollout_forces(self, f: AgentFeatures, module_mask: Tensor, state: State,
                       context: object) -> Tensor:
        """``forward``: the paper's network reads only its features."""
        return self(f, module_mask)

    def forward(self, f: AgentFeatures, module_mask: Tensor) -> Tensor:
        modules = self.forces(f, module_mask)
        # Σ over the four modules, added one by one: ONNX Runtime's ReduceSum over this middle
        # axis (or a matmul with ones, batched over every agent) took 0.2 ms of each
        # evaluation of a 1000-agent batch, four slices and three adds a tenth of that.
        force_sum = modules[:, :, 0]
        for k in range(1, len(MODULES)):
            force_sum = force_sum + modules[:, :, k]
        total = self.recombination(force_sum)
        total = torch.where(f.agent_mask.unsqueeze(-1), total, 0.0)
        return torch.cat([modules, total.unsqueeze(2)], dim=2)
