"""Where and when two walkers would be closest if both kept their velocity: the geometry the
anticipatory pedestrian force reads (the "time to collision" idea of Karamouzas, Skinner and
Guy 2014, with the closest approach in place of the first contact, so that no body radius is
assumed).

For an agent α and a neighbour β with offset r = x_α − x_β [m] (pointing from β to α) and
relative velocity u = v_α − v_β [m/s], their offset after t seconds of straight walking is
r + u t, smallest at

    t* = clamp(−(r·u) / |u|², 0, t_max)     (closing pairs, r·u < 0, have t* > 0)

where it is s = r + u t*, of length d* = |s|. How directly they close in now is
c = max(−r̂·û, 0) ∈ [0, 1]: 1 walking straight at each other, falling to 0 as they reach their
closest approach (r ⟂ u) and 0 from then on (receding), continuously, so a force scaled by c
fades out instead of switching off when a pair passes.

Batched over any leading axes (…, 2); torch only, ONNX-exportable (no branching on values).

Reference:
    Karamouzas, Skinner & Guy (2014), Universal power law governing pedestrian interactions,
    Phys. Rev. Lett. 113, 238701.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import torch
from torch import Tensor

from sfmgnet.physics.planar import PlanarVector

#: Added to |u|² before dividing [m²/s²]: a pair at rest relative to each other (|u| → 0, and
#: with it r·u → 0) gets t* = 0 instead of 0/0.
RELATIVE_SPEED_SQ_FLOOR: Final = 1e-6
#: A pair heading exactly at each other has s = 0 and no side to step to (a force along r
#: would only brake, and a robot that keeps coming runs the walker over); the direction is
#: taken along s + ε exp(−d*/ε) ρ(û), ρ a quarter turn to the right of the relative motion,
#: with this ε [m]: such a pair steps to their right (each its own: they separate). The term
#: fades within a few ε, so a pair passing 0.3 m apart is turned by 4·10⁻⁴ rad; it is the one
#: part of the model that a mirror image does not mirror (a choice of side must break it).
SIDESTEP_BIAS_M: Final = 0.05
#: Floor under lengths when normalising r and u [m, m/s].
_EPS: Final = 1e-6


class ClosestApproach(NamedTuple):
    """The closest approach of each pair (shapes (…,) unless stated).

    Attributes:
        time_s: t* ∈ [0, t_max], seconds until it [s].
        separation: (…, 2) s = r + u t*, from β to α at that moment [m].
        distance_m: d* = |s| [m].
        direction: (…, 2) unit vector along s + ε exp(−d*/ε) ρ(û) (``SIDESTEP_BIAS_M``):
            where a force that keeps the pair apart points.
        closing: c = max(−r̂·û, 0) ∈ [0, 1], how directly the pair closes in now.
    """

    time_s: Tensor
    separation: Tensor
    distance_m: Tensor
    direction: Tensor
    closing: Tensor


class PlanarApproach(NamedTuple):
    """:class:`ClosestApproach` with its vectors as components (:class:`PlanarVector`)."""

    time_s: Tensor
    separation: PlanarVector
    distance_m: Tensor
    direction: PlanarVector
    closing: Tensor


def planar_closest_approach(offset: PlanarVector, relative_velocity: PlanarVector,
                            max_time_s: float) -> PlanarApproach:
    """:func:`closest_approach` on components: offsets r = x_α − x_β [m] and relative
    velocities u = v_α − v_β [m/s] as :class:`PlanarVector` (the formula itself lives here)."""
    r, u = offset, relative_velocity
    # t* = −(r·u) / |u|², clamped to [0, t_max]
    r_dot_u = r.dot(u)
    u_sq = u.dot(u)
    time_s = torch.clamp(-r_dot_u / (u_sq + RELATIVE_SPEED_SQ_FLOOR), 0.0, max_time_s)
    # s = r + u t*
    separation = PlanarVector(r.x + u.x * time_s, r.y + u.y * time_s)
    distance = separation.norm()
    speed = torch.sqrt(u_sq + RELATIVE_SPEED_SQ_FLOOR)
    # s + ε exp(−d*/ε) ρ(û), ρ(û) = (û_y, −û_x): a quarter turn clockwise, to the right of
    # the relative motion
    bias = SIDESTEP_BIAS_M * torch.exp(-distance / SIDESTEP_BIAS_M) / speed
    direction = PlanarVector(separation.x + bias * u.y, separation.y - bias * u.x).unit(_EPS)
    # c = max(−r̂·û, 0) = max(−r·u, 0) / (|r| |u|)
    closing = torch.relu(-r_dot_u) / (r.norm_at_least(_EPS) * speed)
    return PlanarApproach(time_s, separation, distance, direction, closing)


def closest_approach(offset: Tensor, relative_velocity: Tensor, max_time_s: float
                     ) -> ClosestApproach:
    """The closest approach of pairs with offset r = x_α − x_β (…, 2) [m] and relative
    velocity u = v_α − v_β (…, 2) [m/s] if both kept walking straight, looking at most
    ``max_time_s`` ahead (see the module docstring; :func:`planar_closest_approach` on the
    vectors' components)."""
    approach = planar_closest_approach(PlanarVector.of(offset),
                                       PlanarVector.of(relative_velocity), max_time_s)
    return ClosestApproach(approach.time_s, approach.separation.stacked(), approach.distance_m,
                           approach.direction.stacked(), approach.closing)
