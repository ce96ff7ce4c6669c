"""Joint rollout of every agent of a batch of scenes under an acceleration model.

The SFMG baseline rolls out the analytic forces with it; the network's rollout uses the same
loop with the learned modules, so both integrate, clamp and sample identically.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch
from torch import Tensor

from sfmgnet.physics.integrate import Integrator, SemiImplicitEuler, State

#: (state) -> (S, A, F, 2) accelerations [m/s²]; the last entry on F is the total that moves
#: the agents, the others its named components.
AccelerationModel = Callable[[State], Tensor]


class RolloutStart(NamedTuple):
    """Where a rollout starts and what bounds it.

    Attributes:
        state: positions (S, A, 2) [m] and velocities (S, A, 2) [m/s] at "now".
        max_speed: (S, A) speed clamp [m/s].
        context: what the acceleration model needs throughout the rollout and computes once
            from the observed track (for example each agent's desired speed), or None.
    """

    state: State
    max_speed: Tensor
    context: Tensor | None


class Rollout(NamedTuple):
    """Sampled outputs of a rollout, at every ``output_every``-th internal step.

    Attributes:
        positions: (S, A, T, 2) [m] after each output interval.
        velocities: (S, A, T, 2) [m/s] at the same instants.
        forces: (S, A, T, F, 2) [m/s²]: the accelerations at the start of each output
            interval (the ones that drove its first internal step).
    """

    positions: Tensor
    velocities: Tensor
    forces: Tensor


def rollout(
    start: State,
    acceleration: AccelerationModel,
    max_speed: Tensor,
    agent_mask: Tensor,
    n_outputs: int,
    output_every: int,
    dt_s: float,
    integrator: Integrator | None = None,
) -> Rollout:
    """Integrate ``n_outputs × output_every`` internal steps of ``dt_s`` seconds.

    Args:
        start: initial positions (S, A, 2) [m] and velocities (S, A, 2) [m/s].
        max_speed: (S, A) speed clamp [m/s]; agent_mask: (S, A) bool (padding stays put).
    """
    integrator = integrator or SemiImplicitEuler()
    keep = agent_mask.unsqueeze(-1)
    # Padding stays put: at rest, with a speed limit of zero, whatever acceleration it is
    # given (the clamp scales any velocity to 0, so x + 0·dt = x exactly). Set once here, not
    # masked at each of the steps.
    state = State(start.pos, torch.where(keep, start.vel, 0.0))
    limit = torch.where(keep, max_speed.unsqueeze(-1), 0.0)  # (S, A, 1)
    positions, velocities, forces = [], [], []
    for _ in range(n_outputs):
        for internal in range(output_every):
            accelerations = acceleration(state)
            if internal == 0:
                forces.append(accelerations)
            state = integrator.step(state, accelerations[:, :, -1], limit, dt_s)
        positions.append(state.pos)
        velocities.append(state.vel)
    return Rollout(torch.stack(positions, 2), torch.stack(velocities, 2), torch.stack(forces, 2))
