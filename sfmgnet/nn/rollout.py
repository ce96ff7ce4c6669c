"""SFMGNet's rollout: all agents of each scene jointly, the network's total acceleration
integrated at 0.1 s with the simulator's integrator and speed clamp, 48 internal steps
sampled every 4th (12 positions at 0.4 s) with the five accelerations of each output step.

The network is evaluated at every internal step by default (the rate it was trained at). With
``evaluate_every = k`` it is evaluated every k-th step and its accelerations are held in
between (the window still slides every 0.1 s): k = 4 evaluates it once per 0.4 s output step,
a quarter of the work, at a measured cost in accuracy (docs/benchmarks.md)."""

from __future__ import annotations

from typing import Any, Protocol

import torch
from torch import Tensor

from sfmgnet.config import SFMGParams
from sfmgnet.contract import HORIZON_STEPS, SIM_STEP_S, SIM_STEPS_PER_ANNOTATION
from sfmgnet.nn.features import AgentFeatures, scene_features, scene_statics
from sfmgnet.physics.forces import Obstacles
from sfmgnet.physics.integrate import Integrator, State
from sfmgnet.physics.rollout import Rollout, RolloutStart, rollout

#: Internal steps per output (0.4 s / 0.1 s).
STEPS_PER_OUTPUT = SIM_STEPS_PER_ANNOTATION


class RolloutNetwork(Protocol):
    """What the rollout needs of a network: the paper's
    :class:`~sfmgnet.nn.modules.SFMGNet` and the real-data
    :class:`~sfmgnet.nn.calibrated.CalibratedSFMGNet` both are one."""

    #: "synthetic" or "calibrated".
    architecture: str
    #: Window positions at 0.1 s it reads.
    window_steps: int
    #: Whether it reads θ and the group-centroid features (else they are not computed).
    reads_group_geometry: bool

    def start(self, window: Tensor, dt_s: float, params: SFMGParams,
              noise_history: Tensor | None = None) -> RolloutStart:
        """Start state, speed clamp and context of every agent, from its window (and the
        second-difference sums (S, 2) [m²] of tracks seen before, where it reads them)."""
        ...

    def noise_estimate(self, window: Tensor, noise_history: Tensor) -> tuple[Tensor, Tensor]:
        """The scene's own second-difference sums (S, 2) [m²] and the velocity filter's noise
        ratio (S,) with ``noise_history``; zeros where the network has no such statistic."""
        ...

    def rollout_forces(self, f: AgentFeatures, module_mask: Tensor, state: State,
                       context: Any) -> Tensor:
        """(S, A, 5, 2): goal, obstacle, pedestrian, group and total [m/s²]."""
        ...


class WindowedNetworkAcceleration:
    """The acceleration model :func:`~sfmgnet.physics.rollout.rollout` calls once per
    internal step: it slides the agents' position window forward with each new state and
    evaluates the network on it every ``evaluate_every``-th call, returning the last
    evaluation's accelerations in between."""

    def __init__(self, net: RolloutNetwork, window: Tensor, agent_mask: Tensor, goal: Tensor,
                 group_id: Tensor, obstacles: Obstacles, module_mask: Tensor,
                 params: SFMGParams, dt_s: float, evaluate_every: int = 1,
                 context: Any = None) -> None:
        self.net, self.window, self.goal, self.module_mask = net, window, goal, module_mask
        self.context = context
        self.statics = scene_statics(agent_mask, group_id, obstacles, window.dtype)
        self.params, self.dt_s = params, dt_s
        self.evaluate_every = evaluate_every
        self._calls = 0
        self._held: Tensor | None = None
        self._unseen: list[Tensor] = []  # positions since the window was last brought up to date

    def __call__(self, state: State) -> Tensor:
        if self._calls:  # the first call sees the window's own last position
            self._unseen.append(state.pos.unsqueeze(2))
        if self._held is None or self._calls % self.evaluate_every == 0:  # Python ints only
            if self._unseen:  # slide by all the steps since the last evaluation in one cat
                self.window = torch.cat([self.window[:, :, len(self._unseen):], *self._unseen],
                                        dim=2)
                self._unseen = []
            features = scene_features(self.window, self.goal, self.statics,
                                      self.params.fov_half_angle_rad, self.dt_s,
                                      self.net.reads_group_geometry)
            self._held = self.net.rollout_forces(features, self.module_mask, state,
                                                 self.context)
        self._calls += 1
        return self._held


def network_rollout(
    net: RolloutNetwork,
    window: Tensor,
    agent_mask: Tensor,
    goal: Tensor,
    group_id: Tensor,
    obstacles: Obstacles,
    module_mask: Tensor,
    params: SFMGParams | None = None,
    n_outputs: int = HORIZON_STEPS,
    output_every: int = STEPS_PER_OUTPUT,
    dt_s: float = SIM_STEP_S,
    integrator: Integrator | None = None,
    evaluate_every: int = 1,
    plan: Tensor | None = None,
    plan_mask: Tensor | None = None,
    noise_history: Tensor | None = None,
) -> Rollout:
    """Predict every agent of every scene.

    The start state, speed clamp and context are the network's (``net.start``): for the
    paper's model the window's last displacement and 1.3 × its mean speed, for the calibrated
    model its estimate from the whole track.

    Args:
        window: (S, A, n, 2) observed positions at ``dt_s`` [m], n = ``net.window_steps``;
            agent_mask: (S, A) bool.
        goal: (S, A, 2) goal points [m] (e.g. the IMM's); group_id: (S, A), −1 for none.
        module_mask: (4,) 1/0 per module (goal, obstacle, pedestrian, group).
        evaluate_every: internal steps per network evaluation, a divisor of ``output_every``
            (1: every 0.1 s; 4: once per output step, the accelerations held in between).
        plan: (S, A, n_outputs, 2) known future positions [m] of the agents of ``plan_mask``
            (S, A) bool (a robot's own plan), or None: they start at their window's last
            position and move along the plan (:func:`sfmgnet.physics.rollout.rollout`); the
            others react to them through the same forces as to anyone.
        noise_history: (S, 2) second-difference sums [m²] of tracks the caller saw before
            (``net.noise_estimate``'s first output of earlier scenes), pooled into the
            calibrated model's noise ratio; None: the scene's own tracks alone.

    Returns:
        positions (S, A, 12, 2) [m], velocities (S, A, 12, 2) [m/s], forces (S, A, 12, 5, 2)
        [m/s²] (goal, obstacle, pedestrian, group, total at the start of each 0.4 s).
    """
    params = params or SFMGParams()
    if evaluate_every < 1 or output_every % evaluate_every:
        raise ValueError(f"evaluate_every must be a positive divisor of output_every "
                         f"({output_every}), got {evaluate_every}")
    start = net.start(window, dt_s, params, noise_history)
    if plan is not None and plan_mask is not None:  # a plan starts where its agent is
        now = window[:, :, -1]
        start = start._replace(state=State(torch.where(plan_mask[..., None], now,
                                                       start.state.pos), start.state.vel))
    # The features "now" are read where the rollout starts (the calibrated model's estimate
    # p̂ corrects the last annotation by a few centimetres; the paper's model starts on it).
    window = torch.cat([window[:, :, :-1], start.state.pos.unsqueeze(2)], dim=2)
    model = WindowedNetworkAcceleration(net, window, agent_mask, goal, group_id, obstacles,
                                        module_mask, params, dt_s, evaluate_every,
                                        start.context)
    return rollout(start.state, model, max_speed=start.max_speed, agent_mask=agent_mask,
                   n_outputs=n_outputs, output_every=output_every, dt_s=dt_s,
                   integrator=integrator, plan=plan, plan_mask=plan_mask)
