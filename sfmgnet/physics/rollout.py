"""Joint rollout of every agent of a batch of scenes under an acceleration model.

The SFMG baseline rolls out the analytic forces with it; the network's rollout uses the same
loop with the learned modules, so both integrate, clamp and sample identically.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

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
    context: Any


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
    plan: Tensor | None = None,
    plan_mask: Tensor | None = None,
) -> Rollout:
    """Integrate ``n_outputs × output_every`` internal steps of ``dt_s`` seconds.

    Args:
        start: initial positions (S, A, 2) [m] and velocities (S, A, 2) [m/s].
        max_speed: (S, A) speed clamp [m/s]; agent_mask: (S, A) bool (padding stays put).
        plan: (S, A, n_outputs, 2) known future positions at the output steps [m] of the
            agents of ``plan_mask`` (S, A) bool, or None: those agents move along it (straight
            between its points, from their start position, at the speed that takes them
            there) instead of being integrated, and everyone else sees them there.
    """
    integrator = integrator or SemiImplicitEuler()
    keep = agent_mask.unsqueeze(-1)
    # Padding stays put: at rest, with a speed limit of zero, whatever acceleration it is
    # given (the clamp scales any velocity to 0, so x + 0·dt = x exactly). Set once here, not
    # masked at each of the steps.
    state = State(start.pos, torch.where(keep, start.vel, 0.0))
    limit = torch.where(keep, max_speed.unsqueeze(-1), 0.0)  # (S, A, 1)
    follows = None if plan is None or plan_mask is None else (plan_mask & agent_mask)[..., None]
    if follows is not None:
        state = State(state.pos, torch.where(
            follows, (plan[:, :, 0] - start.pos) / (output_every * dt_s), state.vel))
    positions, velocities, forces = [], [], []
    for k in range(n_outputs):
        for internal in range(output_every):
            accelerations = acceleration(state)
            if internal == 0:
                forces.append(accelerations)
            state = integrator.step(state, accelerations[:, :, -1], limit, dt_s)
            if follows is not None and plan is not None:
                state = along_plan(state, follows, plan, start.pos, k, internal, output_every,
                                   dt_s)
        positions.append(state.pos)
        velocities.append(state.vel)
    return Rollout(torch.stack(positions, 2), torch.stack(velocities, 2), torch.stack(forces, 2))


def along_plan(state: State, follows: Tensor, plan: Tensor, start_pos: Tensor, output: int,
               internal: int, output_every: int, dt_s: float) -> State:
    """``state`` with the agents of ``follows`` (S, A, 1) put on their plan after internal
    step ``internal`` of output interval ``output``: straight from the plan's previous point
    (the start for the first) to its next, at the constant velocity that covers it in the
    interval; the velocity is the next interval's from its last internal step on, so the
    other agents' window of positions sees a walker, not a teleport."""
    previous = start_pos if output == 0 else plan[:, :, output - 1]
    target = plan[:, :, output]
    fraction = (internal + 1) / output_every
    position = previous + fraction * (target - previous)
    if internal + 1 == output_every and output + 1 < plan.shape[2]:
        velocity = (plan[:, :, output + 1] - target) / (output_every * dt_s)
    else:
        velocity = (target - previous) / (output_every * dt_s)
    return State(torch.where(follows, position, state.pos), torch.where(follows, velocity,
                                                                        state.vel))
