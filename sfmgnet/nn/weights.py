"""Saving and loading the network's weights: the paper's synthetic-trained SFMGNet (a plain
state dict, as `sfmgnet train --data` writes it) or the real-data calibrated model (a state
dict tagged with its architecture)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from sfmgnet.nn.calibrated import ARCHITECTURE as CALIBRATED
from sfmgnet.nn.calibrated import CalibratedSFMGNet
from sfmgnet.nn.modules import SFMGNet
from sfmgnet.nn.rollout import RolloutNetwork


def save_network(net: SFMGNet | CalibratedSFMGNet, path: Path) -> None:
    """Write ``net``'s weights to ``path``; the calibrated model's carry its architecture."""
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().float().clone() for k, v in net.state_dict().items()}
    if isinstance(net, CalibratedSFMGNet):
        torch.save({"architecture": CALIBRATED, "state_dict": state}, path)
    else:
        torch.save(state, path)


def load_network(path: Path, dtype: torch.dtype = torch.float64) -> RolloutNetwork:
    """The network with the weights at ``path``, in ``dtype`` (inference runs in double,
    like the exported graph; training runs in float32), in eval mode.

    Raises:
        FileNotFoundError: no such file; ValueError: not the weights of either architecture.
    """
    if not path.is_file():
        raise FileNotFoundError(f"model: no such file: {path} (train one with `sfmgnet train`)")
    try:
        loaded = torch.load(path, weights_only=True)
    except (RuntimeError, OSError, EOFError) as error:
        raise ValueError(f"model: {path} is not a weights file: {error}") from error
    calibrated = isinstance(loaded, dict) and loaded.get("architecture") == CALIBRATED
    net: SFMGNet | CalibratedSFMGNet = CalibratedSFMGNet() if calibrated else SFMGNet()
    try:
        net.load_state_dict(loaded["state_dict"] if calibrated else loaded)
    except (RuntimeError, KeyError, TypeError) as error:
        raise ValueError(f"model: {path} does not hold SFMGNet weights: {error}") from error
    if isinstance(net, CalibratedSFMGNet):
        net.prune_switched_off()
    return net.to(dtype).eval()


#: The weights' file in a training run's folder, and their training card's (beside them,
#: ``<name>.train.json``: :func:`training_card`).
WEIGHTS_NAME = "sfmgnet.pt"
CARD_NAME = Path(WEIGHTS_NAME).with_suffix(".train.json").name


def training_card(model: Path) -> dict[str, Any]:
    """The training card of the weights at ``model`` (``<name>.train.json`` beside them), or
    an empty dict."""
    card = model.with_suffix(".train.json")
    return json.loads(card.read_text()) if card.is_file() else {}


def training_scenes(model: Path) -> list[str]:
    """The real scenes the weights at ``model`` were trained on (none for the synthetic-trained
    model)."""
    return list(training_card(model).get("training_scenes", []))
