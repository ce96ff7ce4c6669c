"""SFMGNet's modules (paper section 4, Eqs. 11–15): one small network per force of Eq. 10.

Each module's structure follows its force's formula, so its output can be read as that force
[m/s²]; the recombination turns their sum into the total acceleration. A module that is
switched off (the ablations of Table 2), or whose input is missing (no obstacle, no neighbour,
no group), contributes exactly zero.

Deviations from the paper, where its equations cannot express the force they mimic:

- net2 and net3 take the distance through learnable decays exp(−r d) (r > 0 via softplus); the
  paper's e^{d/W_R} grows with distance.
- net3's second sub-network receives the anisotropy term η (η·e) exactly as Eq. 6 writes it.
- net4's attraction sub-network also receives the gap |C − x| − (N − 1)/2: without it the
  threshold of Eq. 9 cannot be represented.
- The net3 combiner and net4's output layer have no bias, so an agent with no neighbour or no
  group gets exactly zero from them.
"""

from __future__ import annotations

from typing import Final

import torch
from torch import Tensor, nn

from sfmgnet.nn.features import NEIGHBOUR_SLOTS, WINDOW_STEPS, AgentFeatures

#: Module order on the module-mask and force axes: goal (net1), obstacle (net2),
#: pedestrian (net3), group (net4).
MODULES: Final = ("goal", "obstacle", "pedestrian", "group")

#: Module masks of the ablations of Table 2.
ABLATIONS: Final = {
    "att": (1.0, 0.0, 0.0, 0.0),
    "abr": (1.0, 1.0, 0.0, 0.0),
    "abrpr": (1.0, 1.0, 1.0, 0.0),
    "full": (1.0, 1.0, 1.0, 1.0),
}


class GoalModule(nn.Module):
    """net1, Eq. 11: f⁰ = sig(D W_vd) W_vds e_α − tanh(Δp W_vi) W_vis, then aggregated.

    A desired-speed sub-network on the speeds D(t) (sigmoid, rescaled) times e_α, a velocity
    sub-network on the window Δp(t) (tanh, rescaled), and a linear aggregation of the two
    (which can learn (v⁰e − v)/τ).
    """

    def __init__(self, hidden: int = 32, window: int = WINDOW_STEPS) -> None:
        super().__init__()
        self.speed_hidden = nn.Linear(window - 1, hidden)
        self.speed_out = nn.Linear(hidden, 1)
        self.velocity_hidden = nn.Linear(2 * window, hidden)
        self.velocity_out = nn.Linear(hidden, 2)
        self.aggregate = nn.Linear(4, 2)

    def forward(self, f: AgentFeatures) -> Tensor:
        desired_speed = self.speed_out(torch.sigmoid(self.speed_hidden(f.speeds)))  # (S, A, 1)
        desired_velocity = desired_speed * f.goal_direction
        flat = f.delta_p.flatten(start_dim=2)
        velocity = self.velocity_out(torch.tanh(self.velocity_hidden(flat)))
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
        return torch.exp(-nn.functional.softplus(self.rho) * distance.unsqueeze(-1))


class ObstacleModule(nn.Module):
    """net2, Eq. 12: a sigmoid layer on the decayed distance times η_αB, then rescaled."""

    def __init__(self, width: int = 16, hidden: int = 32) -> None:
        super().__init__()
        self.decay = DistanceDecay(width)
        self.hidden = nn.Linear(2 * width, hidden)
        self.out = nn.Linear(hidden, 2)

    def forward(self, f: AgentFeatures) -> Tensor:
        decay = self.decay(f.obstacle_distance)  # (S, A, W)
        z = (decay.unsqueeze(-1) * f.obstacle_direction.unsqueeze(-2)).flatten(start_dim=2)
        force = self.out(torch.sigmoid(self.hidden(z)))
        return torch.where(f.has_obstacle.unsqueeze(-1), force, torch.zeros_like(force))


class PedestrianModule(nn.Module):
    """net3_1..net3_9 (Eq. 13), one per neighbour slot ranked by distance, and the net3
    combiner. The nine instances are one batched set of weights (an einsum over the slot axis
    K), not nine separate layers.

    Each instance: relu(W_A1 · exp(−r₁ d) η) + relu(W_A2 · exp(−r₂ d) η (η·e)), combined
    linearly to a 2-vector; the combiner adds the slots through per-slot 2×2 maps (no bias).
    """

    def __init__(self, width: int = 8, hidden: int = 16, slots: int = NEIGHBOUR_SLOTS) -> None:
        super().__init__()
        self.slots = slots
        self.decay_1 = nn.Parameter(torch.zeros(slots, width))
        self.decay_2 = nn.Parameter(torch.zeros(slots, width))
        init_rate = torch.log(torch.expm1(1.0 / torch.logspace(-1, 0.3, width)))
        with torch.no_grad():
            self.decay_1.copy_(init_rate.expand(slots, -1))
            self.decay_2.copy_(init_rate.expand(slots, -1))
        scale = (1.0 / (2 * width)) ** 0.5
        self.w_1 = nn.Parameter(torch.randn(slots, 2 * width, hidden) * scale)
        self.b_1 = nn.Parameter(torch.zeros(slots, hidden))
        self.w_2 = nn.Parameter(torch.randn(slots, 2 * width, hidden) * scale)
        self.b_2 = nn.Parameter(torch.zeros(slots, hidden))
        self.w_out = nn.Parameter(torch.randn(slots, hidden, 2) * (1.0 / hidden) ** 0.5)
        self.b_out = nn.Parameter(torch.zeros(slots, 2))
        self.combine = nn.Parameter(torch.eye(2).expand(slots, 2, 2).clone())

    def per_neighbour(self, f: AgentFeatures) -> Tensor:
        """(S, A, K, 2): the force each neighbour slot exerts (zero for empty slots)."""
        d = f.neighbour_distance.unsqueeze(-1)  # (S, A, K, 1)
        eta = f.neighbour_direction  # (S, A, K, 2)
        anisotropy = (eta * f.goal_direction.unsqueeze(-2)).sum(-1, keepdim=True)  # η·e
        decay_1 = torch.exp(-nn.functional.softplus(self.decay_1) * d)  # (S, A, K, W)
        decay_2 = torch.exp(-nn.functional.softplus(self.decay_2) * d)
        z_1 = (decay_1.unsqueeze(-1) * eta.unsqueeze(-2)).flatten(start_dim=3)  # (S, A, K, 2W)
        z_2 = (decay_2.unsqueeze(-1) * (eta * anisotropy).unsqueeze(-2)).flatten(start_dim=3)
        h = torch.relu(torch.einsum("sakw,kwh->sakh", z_1, self.w_1) + self.b_1) + torch.relu(
            torch.einsum("sakw,kwh->sakh", z_2, self.w_2) + self.b_2)
        force = torch.einsum("sakh,khc->sakc", h, self.w_out) + self.b_out
        return torch.where(f.neighbour_valid.unsqueeze(-1), force, torch.zeros_like(force))

    def combined(self, per_neighbour: Tensor) -> Tensor:
        """The net3 combiner: Σ_k C_k f_k with a 2×2 map C_k per slot (no bias)."""
        return torch.einsum("sakc,kdc->sad", per_neighbour, self.combine)

    def forward(self, f: AgentFeatures) -> Tensor:
        return self.combined(self.per_neighbour(f))


class GroupModule(nn.Module):
    """net4, Eq. 14: (relu(W_g1 θ V_desired) + relu(W_g2 [n(A, C), gap])) W_G."""

    def __init__(self, hidden: int = 16) -> None:
        super().__init__()
        self.gaze = nn.Linear(2, hidden)
        self.attraction = nn.Linear(3, hidden)
        self.out = nn.Linear(hidden, 2, bias=False)

    def forward(self, f: AgentFeatures) -> Tensor:
        gaze = f.group_theta.unsqueeze(-1) * f.desired_velocity
        attraction = torch.cat([f.centroid_direction, f.centroid_gap.unsqueeze(-1)], dim=-1)
        force = self.out(torch.relu(self.gaze(gaze)) + torch.relu(self.attraction(attraction)))
        return torch.where(f.in_group.unsqueeze(-1), force, torch.zeros_like(force))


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
    """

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
        stacked = stacked * module_mask.to(stacked.dtype)[None, None, :, None]
        return torch.where(f.agent_mask[..., None, None], stacked, torch.zeros_like(stacked))

    def forward(self, f: AgentFeatures, module_mask: Tensor) -> Tensor:
        modules = self.forces(f, module_mask)
        total = self.recombination(modules.sum(dim=2))
        total = torch.where(f.agent_mask.unsqueeze(-1), total, torch.zeros_like(total))
        return torch.cat([modules, total.unsqueeze(2)], dim=2)
