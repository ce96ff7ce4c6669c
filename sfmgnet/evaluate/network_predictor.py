"""SFMGNet (torch) as a predictor of the evaluation harness, and its Table 2 ablations.

Its inputs are built by :func:`sfmgnet.evaluate.graph_predictor.network_inputs`, the very
builder of the exported graph's predictor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.contract import DEFAULT_GOAL_SOURCE
from sfmgnet.evaluate.graph_predictor import covariance_of, network_inputs
from sfmgnet.evaluate.predictors import Prediction
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.nn.rollout import RolloutNetwork, network_rollout
from sfmgnet.nn.weights import load_network
from sfmgnet.physics.forces import Obstacles
from sfmgnet.uncertainty import SpreadCalibration

__all__ = ["SFMGNetPredictor", "load_network"]


@dataclass
class SFMGNetPredictor:
    """The network rolled out from each scene's observed state, in torch.

    The 0.4 s history is interpolated to the 0.1 s window; the goal point lies 10 m along the
    goal direction (by default the IMM's e_α with the scene's destinations and the observed
    social forces, as in training).
    """

    net: RolloutNetwork
    name: str = "sfmgnet"
    ablation: str = "full"
    params: SFMGParams = field(default_factory=SFMGParams)
    goal_config: GoalConfig = field(default_factory=GoalConfig)
    goal_source: str = DEFAULT_GOAL_SOURCE
    #: Each position's covariance (sfmgnet.uncertainty; None: positions only).
    spread: SpreadCalibration | None = None

    @property
    def window_steps(self) -> int:
        return self.net.window_steps

    def predict(self, windows: WindowBatch) -> Prediction:
        return self.run_inputs(network_inputs(windows, self.goal_config, self.goal_source,
                                              self.ablation, self.net.window_steps))

    def run_inputs(self, inputs: dict[str, np.ndarray]) -> Prediction:
        """The rollout of graph-format inputs (:func:`network_inputs`)."""
        x = {k: torch.from_numpy(v) for k, v in inputs.items()}
        obstacles = Obstacles.of_inputs(x)
        with torch.no_grad():
            result = network_rollout(self.net, x["window"], x["agent_mask"], x["goal"],
                                     x["group_id"], obstacles, x["module_mask"], self.params,
                                     plan=x["plan"], plan_mask=x["plan_mask"],
                                     noise_history=x["noise_history"])
            noise_sums, _ = self.net.noise_estimate(x["window"], x["noise_history"])
        positions = result.positions.double().numpy()
        return Prediction(positions, result.forces.double().numpy(),
                          covariance_of(self.spread, inputs["window"], positions),
                          noise_sums.double().numpy())
