"""SFMGNet (torch) as a predictor of the evaluation harness, and its Table 2 ablations."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch

from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.evaluate.goals import goal_points
from sfmgnet.evaluate.predictors import Prediction
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.nn.features import interpolate_window
from sfmgnet.nn.modules import ABLATIONS, SFMGNet
from sfmgnet.nn.rollout import network_rollout
from sfmgnet.physics.forces import Obstacles
from sfmgnet.train.samples import GOAL_DISTANCE_M

#: Default location of the shipped weights.
DEFAULT_MODEL = Path("models/sfmgnet.pt")


def load_network(path: Path) -> SFMGNet:
    """SFMGNet with the weights at ``path`` (a state dict from `sfmgnet train`).

    Raises:
        FileNotFoundError, ValueError: no such file, or weights of another architecture.
    """
    if not path.is_file():
        raise FileNotFoundError(f"--model: no such file: {path} (train one with `sfmgnet train`)")
    net = SFMGNet()
    try:
        net.load_state_dict(torch.load(path, weights_only=True))
    except (RuntimeError, KeyError) as error:
        raise ValueError(f"--model: {path} does not hold SFMGNet weights: {error}") from error
    return net.eval()


@dataclass
class SFMGNetPredictor:
    """The network rolled out from each scene's observed state.

    The 0.4 s history is interpolated to the 0.1 s window; the goal point lies 10 m along the
    IMM's e_α (with the scene's destinations and the observed social forces, as in training).
    """

    net: SFMGNet
    name: str = "sfmgnet"
    ablation: str = "full"
    params: SFMGParams = field(default_factory=SFMGParams)
    goal_config: GoalConfig = field(default_factory=GoalConfig)

    def predict(self, windows: WindowBatch) -> Prediction:
        dtype = torch.float32
        history = torch.as_tensor(windows.history, dtype=dtype)
        mask = torch.as_tensor(windows.agent_mask)
        window = interpolate_window(history, torch.as_tensor(windows.history_mask),
                                    windows.step_s)
        goal = goal_points(windows, self.goal_config, use_imm=True, distance_m=GOAL_DISTANCE_M)
        obstacles = Obstacles(
            torch.as_tensor(windows.segments, dtype=dtype), torch.as_tensor(windows.segment_mask),
            torch.as_tensor(windows.circles, dtype=dtype), torch.as_tensor(windows.circle_mask))
        with torch.no_grad():
            result = network_rollout(self.net, window, mask, torch.as_tensor(goal, dtype=dtype),
                                     torch.as_tensor(windows.group_id), obstacles,
                                     torch.tensor(ABLATIONS[self.ablation]), self.params)
        return Prediction(result.positions.double().numpy(), result.forces.double().numpy())


def network_predictors(model: Path) -> dict[str, SFMGNetPredictor]:
    """sfmgnet and its ablations sfmgnet-att, -abr, -abrpr, all from one set of weights."""
    net = load_network(model)
    names = {"sfmgnet": "full", "sfmgnet-att": "att", "sfmgnet-abr": "abr",
             "sfmgnet-abrpr": "abrpr"}
    return {name: SFMGNetPredictor(net, name, ablation) for name, ablation in names.items()}
