"""The real-data model's pedestrian and group modules: interactions that anticipate.

The paper's net3 (Eq. 13) reads each neighbour's distance and direction now, so it repels a
walker from everyone near, whether they are about to meet or walk side by side, and cannot
tell a crossing from a pair that has already passed. Measured on real scenes, such a
distance-only force cannot lower collisions without costing accuracy (docs/experiments.md).
Real walkers steer by what is about to happen: these modules read the closest approach of
each pair (``sfmgnet.physics.closest_approach``) and the formation of each group.

- :class:`AnticipatoryPedestrianModule` (net3): for each of the nine neighbour slots, a
  repulsion along the separation the pair would have at their closest approach, of magnitude
  c · w(φ) · Σ_j a_j exp(−d*/b_j − t*/T_j): one hidden layer of J exponential units on the
  distance d* and the time t* of the closest approach, with positive output weights a_j, so
  the force is a repulsion that shrinks with both (monotone, as Eq. 4's exp(−d/σ) in d);
  c ∈ [0, 1] is how directly the pair closes in now (0 once they recede) and w(φ) Eq. 5's
  anisotropy λ + (1 − λ)(1 + cos φ)/2 on the neighbour's bearing from the walker's heading.
  No bias anywhere: a pair at rest relative to each other, receding or far apart exerts
  (nearly) nothing.
- :class:`GroupFormationModule` (net4): group members keep the formation they walk in. Eq. 9
  pulls a member towards the group's centroid once it is further than a fixed threshold; here
  the threshold is the member's own offset now, in two dimensions: f = k_p (Δ offset to the
  other members' centroid since now) + k_v (Δ velocity relative to the others' mean velocity
  since now), a spring and a damper about the formation now. A group that walks on as it
  walks now feels nothing; a member whose companions turn, slow or step aside follows them.

Every scalar is a learned softplus (or sigmoid) of a parameter, in the unit its name says.

Reference:
    Karamouzas, Skinner & Guy (2014), Universal power law governing pedestrian interactions,
    Phys. Rev. Lett. 113, 238701; Moussaïd et al. (2010), PLoS ONE 5(4) (groups).
"""

from __future__ import annotations

from typing import Final

import torch
from torch import Tensor, nn

from sfmgnet.contract import ANNOTATION_STEP_S, HORIZON_STEPS
from sfmgnet.nn.modules import sigmoid, softplus, softplus_inverse
from sfmgnet.physics.closest_approach import planar_closest_approach
from sfmgnet.physics.planar import PlanarVector

#: How far ahead a pair's closest approach is looked for [s]: the predicted horizon (4.8 s).
LOOKAHEAD_S: Final = HORIZON_STEPS * ANNOTATION_STEP_S
#: Initial amplitudes a_j [m/s²], distance scales b_j [m] and time scales T_j [s] of the
#: anticipation kernels: a short-range one that keeps walkers from touching and a wider one
#: (the hand-written forces of the feasibility study spanned these).
INITIAL_KERNELS: Final = ((1.0, 0.15, 2.0), (0.2, 0.5, 1.5))
#: Initial anisotropy floor λ of Eq. 5 (a neighbour behind counts this much of one ahead).
INITIAL_ANISOTROPY: Final = 0.3
#: Initial formation gains: k_p [1/s²] and k_v [1/s] (a damped spring of about 1 s).
INITIAL_FORMATION_GAINS: Final = (1.0, 2.0)
#: Floor under a speed when taking the heading of a walker [m/s].
_MIN_SPEED_MPS: Final = 1e-6


class AnticipatoryPedestrianModule(nn.Module):
    """net3 of the real-data model (see the module docstring).

    ``forward`` takes each agent's neighbour slots as offsets r = x_α − x_β (S, A, K, 2) [m]
    and relative velocities u = v_α − v_β (S, A, K, 2) [m/s], their validity (S, A, K) and the
    agent's own velocity (S, A, 2) [m/s]; it returns the summed force (S, A, 2) [m/s²]
    (:meth:`per_neighbour` gives it slot by slot).
    """

    def __init__(self, kernels: tuple[tuple[float, float, float], ...] = INITIAL_KERNELS,
                 anisotropy: float = INITIAL_ANISOTROPY) -> None:
        super().__init__()
        amplitude, distance, time = zip(*kernels, strict=True)
        self.amplitude = nn.Parameter(torch.tensor([softplus_inverse(a) for a in amplitude]))
        self.distance_scale = nn.Parameter(torch.tensor([softplus_inverse(b) for b in distance]))
        self.time_scale = nn.Parameter(torch.tensor([softplus_inverse(t) for t in time]))
        # λ = sigmoid(ℓ) ∈ (0, 1); 1-element, not 0-dim (see CalibratedSFMGNet)
        self.anisotropy_logit = nn.Parameter(torch.full((1,), float(
            torch.logit(torch.tensor(anisotropy)))))

    def constants(self) -> dict[str, float]:
        """The learned kernel constants, in their units."""
        values = {"pedestrian_anisotropy": float(sigmoid(self.anisotropy_logit.detach()))}
        for j, (a, b, t) in enumerate(zip(softplus(self.amplitude.detach()),
                                          softplus(self.distance_scale.detach()),
                                          softplus(self.time_scale.detach()), strict=True)):
            values |= {f"pedestrian_kernel{j}_mps2": float(a),
                       f"pedestrian_kernel{j}_distance_m": float(b),
                       f"pedestrian_kernel{j}_time_s": float(t)}
        return values

    def magnitude(self, distance_m: Tensor, time_s: Tensor) -> Tensor:
        """Σ_j a_j exp(−d*/b_j − t*/T_j) [m/s²] for closest approaches at ``distance_m`` [m]
        in ``time_s`` [s] (any shape, the result the same).

        The J kernels are added one by one, each rate a 1-element slice: an extra kernel axis
        would make every op of the sum a (…, J) broadcast, slow in the exported graph
        (see :class:`~sfmgnet.physics.planar.PlanarVector`)."""
        rate_d = 1.0 / softplus(self.distance_scale)
        rate_t = 1.0 / softplus(self.time_scale)
        amplitude = softplus(self.amplitude)
        terms = [amplitude[j:j + 1] * torch.exp(-(distance_m * rate_d[j:j + 1]
                                                  + time_s * rate_t[j:j + 1]))
                 for j in range(amplitude.shape[0])]  # J, fixed when the graph is traced
        total = terms[0]
        for term in terms[1:]:
            total = total + term
        return total

    def planar_per_neighbour(self, offset: PlanarVector, relative_velocity: PlanarVector,
                             valid: Tensor, velocity: PlanarVector) -> PlanarVector:
        """:meth:`per_neighbour` on components (:class:`~sfmgnet.physics.planar.
        PlanarVector`): offsets and relative velocities (S, A, K) each, the agent's velocity
        (S, A) each; the formula lives here."""
        approach = planar_closest_approach(offset, relative_velocity, LOOKAHEAD_S)
        # Eq. 5: w = λ + (1 − λ)(1 + cos φ)/2, cos φ = −η_αβ·ê_α (β ahead of α: cos φ > 0);
        # r = x_α − x_β points from β to α, so cos φ = −r̂·ê.
        heading = velocity.unit(_MIN_SPEED_MPS)
        bearing = offset.unit(_MIN_SPEED_MPS)
        cos_phi = -(bearing.x * heading.x.unsqueeze(2) + bearing.y * heading.y.unsqueeze(2))
        floor = sigmoid(self.anisotropy_logit)
        weight = floor + (1.0 - floor) * (1.0 + cos_phi) / 2.0
        size = approach.closing * weight * self.magnitude(approach.distance_m, approach.time_s)
        return PlanarVector(torch.where(valid, size * approach.direction.x, 0.0),
                            torch.where(valid, size * approach.direction.y, 0.0))

    def planar_forward(self, offset: PlanarVector, relative_velocity: PlanarVector,
                       valid: Tensor, velocity: PlanarVector) -> PlanarVector:
        """:meth:`forward` on components: the force summed over the slots, (S, A) each."""
        slots = self.planar_per_neighbour(offset, relative_velocity, valid, velocity)
        return PlanarVector(slots.x.sum(dim=2), slots.y.sum(dim=2))

    def per_neighbour(self, offset: Tensor, relative_velocity: Tensor, valid: Tensor,
                      velocity: Tensor) -> Tensor:
        """(S, A, K, 2): the force each neighbour slot exerts [m/s²] (zero where invalid)."""
        return self.planar_per_neighbour(PlanarVector.of(offset),
                                         PlanarVector.of(relative_velocity), valid,
                                         PlanarVector.of(velocity)).stacked()

    def forward(self, offset: Tensor, relative_velocity: Tensor, valid: Tensor,
                velocity: Tensor) -> Tensor:
        return self.planar_forward(PlanarVector.of(offset), PlanarVector.of(relative_velocity),
                                   valid, PlanarVector.of(velocity)).stacked()


class GroupFormationModule(nn.Module):
    """net4 of the real-data model (see the module docstring): f = k_p Δo + k_v Δw with Δo the
    change of the offset to the other members' centroid since now and Δw that of the velocity
    relative to their mean velocity."""

    def __init__(self, gains: tuple[float, float] = INITIAL_FORMATION_GAINS) -> None:
        super().__init__()
        self.gains = nn.Parameter(torch.tensor([softplus_inverse(g) for g in gains]))

    def constants(self) -> dict[str, float]:
        """k_p [1/s²] and k_v [1/s]."""
        k_p, k_v = softplus(self.gains.detach())
        return {"formation_position_gain_per_s2": float(k_p),
                "formation_velocity_gain_per_s": float(k_v)}

    def forward(self, others_weights: Tensor, displacement: Tensor, velocity_change: Tensor,
                in_group: Tensor) -> Tensor:
        """(S, A, 2) [m/s²].

        Args:
            others_weights: (S, A, A), row α averaging α's other group members
                (``GroupMembership.others_weights``).
            displacement: (S, A, 2) each agent's position minus its position now [m];
            velocity_change: (S, A, 2) its velocity minus its velocity now [m/s];
            in_group: (S, A) bool.
        """
        # Δo = (C_others − x) − (C_others − x)_now = W D − D, for D = x − x_now (W's rows sum
        # to 1 over the others); likewise Δw with the velocities.
        offset_change = torch.matmul(others_weights, displacement) - displacement
        relative_velocity_change = torch.matmul(others_weights, velocity_change) - velocity_change
        k = softplus(self.gains)
        force = k[0] * offset_change + k[1] * relative_velocity_change
        return torch.where(in_group.unsqueeze(-1), force, 0.0)
