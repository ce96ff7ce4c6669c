"""Training samples from a synthetic crowd: the network's features at every simulator step and
the simulator's force components as targets.

e_α is what the IMM estimates at inference: one GoalTracker runs online over every track of
the split at the 0.4 s annotation step, fed the social accelerations computed from the
observed positions (no goal), and each sample takes the latest estimate. Per-neighbour targets
of net3_1..net3_9 are recomputed from the recorded states with the simulator's own pair
formula, gathered in the features' neighbour order.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.contract import (
    ANNOTATION_STEP_S,
    FORCE_COMPONENTS,
    GOAL_DISTANCE_M,
    PREDICTED_FORCES,
)
from sfmgnet.goals.tracker import GoalTracker
from sfmgnet.nn.features import (
    NEIGHBOUR_SLOTS,
    WINDOW_STEPS,
    AgentFeatures,
    agent_features,
    interpolate_window,
)
from sfmgnet.physics.forces import (
    Obstacles,
    desired_direction,
    pedestrian_repulsion_pairs,
    social_accelerations,
)
from sfmgnet.physics.geometry import pair_geometry
from sfmgnet.sim.crowd import SyntheticCrowd

logger = logging.getLogger(__name__)

#: Order of the target components on their axis: the four modules, then the total.
TARGETS = PREDICTED_FORCES


@dataclass(frozen=True)
class Samples:
    """N training samples, stored as one scene of N agents so the modules run on them as is.

    Attributes:
        features: AgentFeatures with leading dims (1, N).
        targets: (1, N, 5, 2) goal, obstacle, pedestrian, group, total [m/s²].
        neighbour_targets: (1, N, K, 2) force of each neighbour slot [m/s²].
    """

    features: AgentFeatures
    targets: Tensor
    neighbour_targets: Tensor

    def __len__(self) -> int:
        return self.targets.shape[1]

    def take(self, index: Tensor) -> Samples:
        """The samples ``index`` (1-d) as a new Samples."""
        return Samples(
            AgentFeatures(*(field[:, index] for field in self.features)),
            self.targets[:, index],
            self.neighbour_targets[:, index],
        )


def imm_directions(crowd: SyntheticCrowd, runs: np.ndarray, config: GoalConfig,
                   params: SFMGParams, annotated: np.ndarray | None = None,
                   phase: int = 0) -> np.ndarray:
    """e_α of every agent at every annotation step, as an online IMM sees it.

    Args:
        annotated: (R, T_annotation, A, 2) the positions the IMM sees (e.g. with annotation
            noise); None: the simulator's, every ``0.4 s / dt`` steps from step ``phase``.

    Returns:
        (R, T_annotation, A, 2); zero where the track is not (yet) estimated.
    """
    stride = round(ANNOTATION_STEP_S / crowd.dt_s)
    position = crowd.position[runs, phase::stride] if annotated is None else annotated
    active = crowd.active[runs, phase::stride]
    n_runs, n_steps, n_agents, _ = position.shape
    obstacles = Obstacles(torch.as_tensor(crowd.segments[runs], dtype=torch.float64),
                          torch.as_tensor(crowd.segment_mask[runs]),
                          torch.as_tensor(crowd.circles[runs], dtype=torch.float64),
                          torch.as_tensor(crowd.circle_mask[runs]))
    group_id = torch.as_tensor(crowd.group_id[runs])
    ids = np.array([f"{r}:{a}" for r in range(n_runs) for a in range(n_agents)]).reshape(
        n_runs, n_agents)
    tracker = GoalTracker(config)
    directions = np.zeros((n_runs, n_steps, n_agents, 2))
    force = np.zeros((n_runs, n_agents, 2))
    for step in range(n_steps):
        seen = active[:, step]
        tracker.update(ids[seen].tolist(), position[:, step][seen], step * ANNOTATION_STEP_S,
                       force[seen])
        estimate = tracker.estimate(ids[seen].tolist())
        directions[:, step][seen] = estimate.direction
        if step > 0:
            both = torch.as_tensor(seen & active[:, step - 1])
            force = social_accelerations(
                torch.as_tensor(position[:, step], dtype=torch.float64),
                torch.as_tensor(position[:, step - 1], dtype=torch.float64), both, group_id,
                obstacles, ANNOTATION_STEP_S, params).numpy()
    return directions


def build_samples(crowd: SyntheticCrowd, split: str, goal_config: GoalConfig,
                  params: SFMGParams, max_samples: int | None = None, seed: int = 0,
                  annotation_noise_m: float | None = None) -> Samples:
    """Samples of every agent with a full observation window in ``split``.

    Two ways to make the window:

    - ``annotation_noise_m=None``: the simulator's exact positions of the last 10 steps, at
      every simulator step.
    - a number: as at inference on real data. At every 0.4 s annotation step the positions
      are sampled, Gaussian noise of that std [m] is added (the same noisy samples feed the
      IMM), and the window is interpolated from the last four annotation steps; every agent
      annotated at the last two steps is in the scene. Targets stay the simulator's.

    Args:
        max_samples: keep at most this many, drawn at random with ``seed``.
    """
    runs = crowd.runs_in(split)
    stride = round(ANNOTATION_STEP_S / crowd.dt_s)
    dtype = torch.float32
    position = torch.as_tensor(crowd.position[runs])
    active = torch.as_tensor(crowd.active[runs])
    goal_true = torch.as_tensor(crowd.goal[runs])
    group_id = torch.as_tensor(crowd.group_id[runs])
    obstacles = Obstacles(torch.as_tensor(crowd.segments[runs]),
                          torch.as_tensor(crowd.segment_mask[runs]),
                          torch.as_tensor(crowd.circles[runs]),
                          torch.as_tensor(crowd.circle_mask[runs]))
    component = {name: FORCE_COMPONENTS.index(name) for name in TARGETS[:4]}
    history_steps = 4  # 1.2 s of annotations cover the 0.9 s window
    parts: list[tuple[AgentFeatures, Tensor, Tensor]] = []

    def add(t: int, window: Tensor, mask: Tensor, e_alpha: Tensor) -> None:
        full = active[:, t - WINDOW_STEPS + 1:t + 1].all(dim=1) & mask
        if not full.any():
            return
        pos = window[:, :, -1]
        features = agent_features(window, mask, pos + GOAL_DISTANCE_M * e_alpha, group_id,
                                  obstacles, params.fov_half_angle_rad, crowd.dt_s)
        forces = torch.as_tensor(crowd.forces[runs, t])
        targets = torch.stack([forces[:, :, component[n]] for n in TARGETS[:4]]
                              + [torch.as_tensor(crowd.total[runs, t])], dim=2)
        # Per-neighbour targets from the true states, in the features' neighbour order.
        true_pos = position[:, t]
        pairs = pair_geometry(true_pos, mask)
        heading = desired_direction(true_pos, goal_true, params.distance_eps_m)
        per_pair = pedestrian_repulsion_pairs(pairs, heading, params.V0, params.sigma,
                                              params.lambda_)
        per_slot = torch.gather(per_pair, 2, features.neighbour_index.unsqueeze(-1).expand(
            -1, -1, -1, 2))
        per_slot = torch.where(features.neighbour_valid.unsqueeze(-1), per_slot,
                               torch.zeros_like(per_slot))
        parts.append((AgentFeatures(*(field[full] for field in features)), targets[full],
                      per_slot[full]))

    if annotation_noise_m is None:
        directions = imm_directions(crowd, runs, goal_config, params)
        for t in range(WINDOW_STEPS - 1, position.shape[1]):
            window = position[:, t - WINDOW_STEPS + 1:t + 1].permute(0, 2, 1, 3)
            add(t, window, active[:, t], torch.as_tensor(directions[:, t // stride], dtype=dtype))
    else:
        rng = np.random.default_rng([seed, 1 + ("train", "dev", "test").index(split)])
        # Every phase of the 0.4 s grid against the 0.1 s steps is a valid annotation grid.
        for phase in range(stride):
            clean = crowd.position[runs, phase::stride].astype(np.float64)
            annotated = clean + rng.normal(0.0, annotation_noise_m, clean.shape)
            directions = imm_directions(crowd, runs, goal_config, params, annotated, phase)
            annotated_t = torch.as_tensor(annotated, dtype=dtype)
            annotated_active = active[:, phase::stride]
            for k in range(history_steps - 1, annotated.shape[1]):
                seen = annotated_active[:, k - history_steps + 1:k + 1].permute(0, 2, 1)
                history = annotated_t[:, k - history_steps + 1:k + 1].permute(0, 2, 1, 3)
                window = interpolate_window(torch.where(seen[..., None], history, 0.0), seen,
                                            ANNOTATION_STEP_S, WINDOW_STEPS, crowd.dt_s)
                t = phase + k * stride
                if t >= WINDOW_STEPS - 1:
                    add(t, window, seen[:, :, -1] & seen[:, :, -2],
                        torch.as_tensor(directions[:, k], dtype=dtype))
    features = AgentFeatures(*(torch.cat([p[0][i] for p in parts])[None]
                               for i in range(len(AgentFeatures._fields))))
    samples = Samples(features, torch.cat([p[1] for p in parts])[None],
                      torch.cat([p[2] for p in parts])[None])
    if max_samples is not None and len(samples) > max_samples:
        generator = torch.Generator().manual_seed(seed)
        samples = samples.take(torch.randperm(len(samples), generator=generator)[:max_samples])
    logger.info("%s: %d samples from %d runs", split, len(samples), len(runs))
    return samples


__all__ = ["NEIGHBOUR_SLOTS", "TARGETS", "Samples", "build_samples", "imm_directions"]
