"""The rollout graph's input format built from a WindowBatch, and the exported graph as a
predictor of the evaluation harness (through :class:`sfmgnet.engine.Engine`).

Nothing here imports torch: ``sfmgnet evaluate --predictors sfmgnet-onnx`` and the Ray actors
that score with the ONNX engine start without it (the torch predictor, in
``network_predictor``, builds its inputs here too).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sfmgnet.config import GoalConfig
from sfmgnet.contract import ABLATIONS, DEFAULT_GOAL_SOURCE, GOAL_DISTANCE_M, HORIZON_STEPS
from sfmgnet.engine import Engine
from sfmgnet.engine_contract import WINDOW_STEPS
from sfmgnet.evaluate.goals import goal_points
from sfmgnet.evaluate.predictors import Prediction
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.tracks import grid_windows
from sfmgnet.uncertainty import SpreadCalibration, position_covariance


def network_inputs(windows: WindowBatch, goal_config: GoalConfig, goal_source: str,
                   ablation: str = "full", window_steps: int = WINDOW_STEPS
                   ) -> dict[str, np.ndarray]:
    """A WindowBatch in the rollout graph's input format (``engine_contract.INPUTS``): the
    0.4 s history resampled to the model's 0.1 s window of ``window_steps`` positions
    (:func:`sfmgnet.tracks.grid_windows`, which training's ``interpolate_window`` wraps), the
    goal point 10 m along the chosen goal direction. The torch predictor and the ONNX one both
    start from this."""
    window = grid_windows(windows.history.astype(np.float64), windows.history_mask.astype(bool),
                          windows.step_s, window_steps)
    goal = goal_points(windows, goal_config, goal_source, GOAL_DISTANCE_M)
    return {
        "window": window,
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
        "noise_history": np.zeros((windows.n_scenes, 2)),  # stateless: own tracks alone
    }


@dataclass
class SFMGNetONNXPredictor:
    """The exported graph in ONNX Runtime (through :class:`sfmgnet.engine.Engine`), on the very
    inputs :class:`~sfmgnet.evaluate.network_predictor.SFMGNetPredictor` builds."""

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
        positions, _, forces, noise_sums, _ = self.engine.run_many_padded(inputs)
        return Prediction(positions, forces,
                          covariance_of(self.spread, inputs["window"], positions), noise_sums)


def covariance_of(spread: SpreadCalibration | None, window: np.ndarray, positions: np.ndarray
                  ) -> np.ndarray | None:
    """(S, A, 12, 3) each position's covariance from the graph-format ``window``, or None."""
    return None if spread is None else position_covariance(spread, window, positions)
