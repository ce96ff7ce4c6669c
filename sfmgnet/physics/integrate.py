"""Time integration of Eq. 10 with the speed clamp of the social force model.

The integrator is an object, not a flag: the simulator and the network's rollout take one.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import torch
from torch import Tensor

#: Speeds below this are treated as standing still when the clamp rescales a velocity [m/s].
_SPEED_EPS_MPS = 1e-9


class State(NamedTuple):
    """Kinematic state of every agent: pos (S, A, 2) [m], vel (S, A, 2) [m/s]."""

    pos: Tensor
    vel: Tensor


def clamp_speed(vel: Tensor, max_speed: Tensor) -> Tensor:
    """Scale velocities down so that |v| ≤ max_speed, keeping their direction.

    Args:
        vel: (S, A, 2) [m/s]; max_speed: (S, A) [m/s], or (S, A, 1) (what a rollout passes:
            it shapes the limit once, not at each of its steps).
    """
    if max_speed.dim() == vel.dim() - 1:
        max_speed = max_speed.unsqueeze(-1)
    speed = torch.linalg.vector_norm(vel, dim=-1, keepdim=True)
    # factor = min(1, v_max / |v|); the floor avoids 0/0 for agents at rest.
    factor = (max_speed / speed.clamp_min(_SPEED_EPS_MPS)).clamp(max=1.0)
    return vel * factor


class Integrator(Protocol):
    def step(self, state: State, acc: Tensor, max_speed: Tensor, dt_s: float) -> State:
        """Advance ``state`` by ``dt_s`` seconds under acceleration ``acc`` (S, A, 2) [m/s²],
        speeds clamped at ``max_speed`` (S, A) or (S, A, 1) [m/s]."""
        ...


class SemiImplicitEuler:
    """v ← clamp(v + a·dt), then x ← x + v·dt (the new velocity moves the agent).

    Symplectic for the conservative parts of the model and the default of this project.
    """

    def step(self, state: State, acc: Tensor, max_speed: Tensor, dt_s: float) -> State:
        vel = clamp_speed(state.vel + acc * dt_s, max_speed)
        return State(state.pos + vel * dt_s, vel)


class ExplicitEuler:
    """x ← x + v·dt with the old velocity, then v ← clamp(v + a·dt)."""

    def step(self, state: State, acc: Tensor, max_speed: Tensor, dt_s: float) -> State:
        pos = state.pos + state.vel * dt_s
        return State(pos, clamp_speed(state.vel + acc * dt_s, max_speed))
