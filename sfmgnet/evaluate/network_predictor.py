"""SFMGNet (torch) as a predictor of the evaluation harness, and its Table 2 ablations."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.contract import DEFAULT_GOAL_SOURCE, GOAL_DISTANCE_M, HORIZON_STEPS
from sfmgnet.engine import Engine
from sfmgnet.engine_contract import WINDOW_STEPS
from sfmgnet.evaluate.goals import goal_points
from sfmgnet.evaluate.predictors import Prediction
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.nn.features import interpolate_window
from sfmgnet.nn.modules import ABLATIONS
from sfmgnet.nn.rollout import RolloutNetwork, network_rollout
from sfmgnet.nn.weights import load_network
from sfmgnet.physics.forces import Obstacles
from sfmgnet.uncertainty import SpreadCalibration, position_covariance

__all__ = ["load_network", "network_inputs"]


def network_inputs(windows: WindowBatch, goal_config: GoalConfig, goal_source: str,
                   ablation: str = "full", window_steps: int = WINDOW_STEPS
                   ) -> dict[str, np.ndarray]:
    """A WindowBatch in the rollout graph's input format (``engine_contract.INPUTS``): the
    0.4 s history interpolated to the model's 0.1 s window of ``window_steps`` positions, the
    goal point 10 m along the chosen goal direction. The torch predictor and the ONNX one both
    start from this."""
    window = interpolate_window(torch.as_tensor(windows.history, dtype=torch.float64),
                                torch.as_tensor(windows.history_mask), windows.step_s,
                                window_steps)
    goal = goal_points(windows, goal_config, goal_source, GOAL_DISTANCE_M)
    return {
        "window": window.numpy().astype(np.float64),
        "agent_mask": windows.agent_mask.astype(bool),
        "goal": goal.astype(np.float64),
        "group_id": windows.group_id.astype(np.int64),
        "segments": windows.segments.astype(np.float64),
        "segment_mask": windows.segment_mask.astype(bool),
        "circles": windows.circles.astype(np.float64),
        "circle_mask": windows.circle_mask.astype(bool),
        "module_mask": np.asarray(ABLATIONS[ablation], np.float64),
        "plan": np.zeros((*windows.agent_mask.shape, HORIZON_STEPS, 2)),
        "plan_mask": np.zeros(windows.agent_mask.shape, bool),
    }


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
                                     plan=x["plan"], plan_mask=x["plan_mask"])
        positions = result.positions.double().numpy()
        return Prediction(positions, result.forces.double().numpy(),
                          covariance_of(self.spread, inputs["window"], positions))


@dataclass
class SFMGNetONNXPredictor:
    """The exported graph in ONNX Runtime (through :class:`sfmgnet.engine.Engine`), on the very
    inputs :class:`SFMGNetPredictor` builds."""

    engine: Engine
    name: str = "sfmgnet-onnx"
    ablation: str = "full"
    goal_config: GoalConfig = field(default_factory=GoalConfig)
    goal_source: str = DEFAULT_GOAL_SOURCE

    @property
    def window_steps(self) -> int:
        return self.engine.window_steps

    @property
    def spread(self) -> SpreadCalibration | None:
        """The card's spread calibration (None: the graph states none)."""
        return self.engine.spread

    def predict(self, windows: WindowBatch) -> Prediction:
        return self.run_inputs(network_inputs(windows, self.goal_config, self.goal_source,
                                              self.ablation, self.engine.window_steps))

    def run_inputs(self, inputs: dict[str, np.ndarray]) -> Prediction:
        """The rollout of graph-format inputs (:func:`network_inputs`)."""
        positions, _, forces = self.engine.run_many_padded(inputs)
        return Prediction(positions, forces,
                          covariance_of(self.spread, inputs["window"], positions))


def covariance_of(spread: SpreadCalibration | None, window: np.ndarray, positions: np.ndarray
                  ) -> np.ndarray | None:
    """(S, A, 12, 3) each position's covariance from the graph-format ``window``, or None."""
    return None if spread is None else position_covariance(spread, window, positions)
