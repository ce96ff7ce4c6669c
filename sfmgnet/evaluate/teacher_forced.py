"""The paper's evaluation protocol, which feeds the ground truth into every predicted step.

Never the default: ``sfmgnet evaluate --protocol teacher-forced`` prints it beside the honest
table so users see where the paper's 0.15/0.26 comes from. What the authors' published
evaluation notebook does, step k = 0..11 of the 12-step horizon (0.4 s each):

- the velocity the step starts from is the *true* velocity of annotation step k − 1, a central
  difference (p[k] − p[k − 2]) / 0.8 s that already contains the position to be predicted;
- obstacle, neighbour and group features are those of the *true* positions at step k;
- the network's total acceleration a updates it once over the whole 0.4 s,
  v = v_true + a·0.4 (speed clamped at 1.3 |v_true|), and the prediction is the previous
  *predicted* position plus v·0.4.

Here the observation window the network sees is the observed and predicted 0.4 s positions
resampled to 0.1 s, as in the honest rollout. ``cv`` under this protocol is the same loop with
a = 0: it shows how much of the score is the leaked velocity alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from sfmgnet.contract import ABLATIONS, GOAL_DISTANCE_M
from sfmgnet.evaluate.goals import goal_points
from sfmgnet.evaluate.network_predictor import SFMGNetPredictor
from sfmgnet.evaluate.predictors import Prediction
from sfmgnet.evaluate.windows import HORIZON_STEPS, OBSERVED_STEPS, WindowBatch
from sfmgnet.nn.features import agent_features, interpolate_window
from sfmgnet.physics.forces import Obstacles
from sfmgnet.physics.integrate import clamp_speed

#: The protocols of ``sfmgnet evaluate``: "rollout" (predict from the observation alone) and
#: the paper's "teacher-forced" (every step handed the true velocity and neighbours).
PROTOCOLS = ("rollout", "teacher-forced")


def true_velocities(windows: WindowBatch) -> tuple[np.ndarray, np.ndarray]:
    """The velocity each predicted step k starts from under the paper's protocol: the central
    difference around annotation step OBS + k − 1, (p[OBS + k] − p[OBS + k − 2]) / (2 step).

    Returns:
        velocities (S, A, 12, 2) [m/s] and their mask (S, A, 12) (both positions annotated).
    """
    positions = np.concatenate([windows.history, windows.future], axis=2)
    known = np.concatenate([windows.history_mask, windows.future_mask], axis=2)
    ahead = slice(OBSERVED_STEPS, OBSERVED_STEPS + HORIZON_STEPS)
    behind = slice(OBSERVED_STEPS - 2, OBSERVED_STEPS - 2 + HORIZON_STEPS)
    velocity = (positions[:, :, ahead] - positions[:, :, behind]) / (2 * windows.step_s)
    return velocity, known[:, :, ahead] & known[:, :, behind]


@dataclass(frozen=True)
class TeacherForcedConstantVelocity:
    """The protocol's loop with zero acceleration: p̂[k] = p̂[k − 1] + v_true[k] · step."""

    name: str = "cv"

    def predict(self, windows: WindowBatch) -> Prediction:
        velocity, known = true_velocities(windows)
        velocity = np.where(known[..., None], velocity, 0.0)
        now = windows.history[:, :, OBSERVED_STEPS - 1]
        return Prediction(now[:, :, None] + np.cumsum(velocity * windows.step_s, axis=2))


@dataclass
class TeacherForcedSFMGNet(SFMGNetPredictor):
    """SFMGNet under the paper's protocol (see the module docstring); the same settings as
    the honest :class:`SFMGNetPredictor`."""

    def predict(self, windows: WindowBatch) -> Prediction:
        dtype = torch.float64
        step_s = windows.step_s
        velocity_np, known_np = true_velocities(windows)
        true_velocity = torch.as_tensor(velocity_np, dtype=dtype)
        truth = torch.as_tensor(np.concatenate([windows.history, windows.future], axis=2),
                                dtype=dtype)
        truth_mask = torch.as_tensor(np.concatenate([windows.history_mask,
                                                     windows.future_mask], axis=2))
        agent_mask = torch.as_tensor(windows.agent_mask)
        goal = torch.as_tensor(goal_points(windows, self.goal_config, self.goal_source,
                                           GOAL_DISTANCE_M), dtype=dtype)
        group_id = torch.as_tensor(windows.group_id)
        obstacles = Obstacles(
            torch.as_tensor(windows.segments, dtype=dtype), torch.as_tensor(windows.segment_mask),
            torch.as_tensor(windows.circles, dtype=dtype), torch.as_tensor(windows.circle_mask))
        module_mask = torch.tensor(ABLATIONS[self.ablation])
        history = torch.as_tensor(windows.history, dtype=dtype)
        history_mask = torch.as_tensor(windows.history_mask)
        previous = history[:, :, -1]
        positions, forces = [], []
        with torch.no_grad():
            for k in range(HORIZON_STEPS):
                step = OBSERVED_STEPS + k
                present = agent_mask & truth_mask[:, :, step] & torch.as_tensor(known_np[:, :, k])
                window = interpolate_window(history, history_mask, step_s)
                # The same window shape, moved so that it ends at the true position of step k:
                # the geometry (obstacle, neighbours, group) is that of the truth.
                truth_now = torch.where(present.unsqueeze(-1), truth[:, :, step], previous)
                at_truth = window - window[:, :, -1:] + truth_now.unsqueeze(2)
                features = agent_features(at_truth, present, goal, group_id, obstacles,
                                          self.params.fov_half_angle_rad)
                accelerations = self.net(features, module_mask)
                v_true = torch.where(present.unsqueeze(-1), true_velocity[:, :, k],
                                     torch.zeros_like(previous))
                speed_limit = self.params.max_speed_factor * torch.linalg.vector_norm(
                    v_true, dim=-1)
                velocity = clamp_speed(v_true + accelerations[:, :, -1] * step_s, speed_limit)
                current = previous + velocity * step_s
                positions.append(current)
                forces.append(accelerations)
                history = torch.cat([history[:, :, 1:], current.unsqueeze(2)], dim=2)
                history_mask = torch.cat([history_mask[:, :, 1:],
                                          torch.ones_like(history_mask[:, :, :1])], dim=2)
                previous = current
        return Prediction(torch.stack(positions, dim=2).double().numpy(),
                          torch.stack(forces, dim=2).double().numpy())
