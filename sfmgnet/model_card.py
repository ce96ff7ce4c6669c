"""The model card of an exported graph, typed: what ``sfmgnet export`` writes beside the
``.onnx`` (model_export/card.py) and what the engine reads back once, at load
(sfmgnet/engine.py), for ``GET /v1/model`` and every other reader. No torch, no ONNX Runtime.

A card is JSON (``<model>.json``); :meth:`ModelCard.from_json` checks each field it reads and
raises :class:`ModelCardError` naming the field, so a broken card stops the load instead of a
request. Fields an old or hand-written card lacks take the defaults below.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from sfmgnet.contract import DEFAULT_GOAL_SOURCE, GOAL_SOURCES, SIM_STEP_S
from sfmgnet.goals.modes import ModeCalibration
from sfmgnet.uncertainty import SpreadCalibration

#: The shipped model (its card ``models/sfmgnet.json``): what the service, the evaluation's
#: ``sfmgnet-onnx`` and the export default to.
SHIPPED_MODEL = Path("models/sfmgnet.onnx")


class ModelCardError(ValueError):
    """The model file and its card do not belong together, or the card is unusable."""


def card_path_for(model_path: Path) -> Path:
    """The card sits beside the model: ``sfmgnet.onnx`` → ``sfmgnet.json``."""
    return Path(model_path).with_suffix(".json")


@dataclass(frozen=True, kw_only=True)
class ModelCard:
    """An exported graph's card.

    Attributes:
        onnx_sha256: the graph file's hash (the engine refuses a file with another).
        contract: the graph's inputs and outputs (``engine_contract.contract_description``).
        model, architecture ("calibrated" real-data or "synthetic"), version: what it is.
        onnx, weights: file names; weights_sha256, training_data_sha256: their hashes.
        opset, nodes: of the ONNX graph.
        evaluate_every: network evaluations every this many 0.1 s steps;
            network_update_s: the resulting interval [s].
        training_scenes: real scenes it was trained on; training, constants: what the
            training reported (free-form, shown as is).
        goal_source: where its goal direction comes from (``contract.GOAL_SOURCES``).
        mode_calibration: how its modes get their probabilities (None: it has none).
        spread: how each predicted position's covariance is computed from the prediction
            (sfmgnet.uncertainty; None: predictions carry none).
        parity: the export's measured agreement with torch (free-form).
        compiled: the fixed-shape buckets of the latency path (None: none).
    """

    model: str = "sfmgnet"
    architecture: str = ""
    version: str = ""
    onnx: str = ""
    onnx_sha256: str
    weights: str = ""
    weights_sha256: str = ""
    training_data_sha256: str = ""
    opset: int = 0
    nodes: int = 0
    evaluate_every: int = 1
    network_update_s: float = SIM_STEP_S
    contract: Mapping[str, Any]
    training_scenes: tuple[str, ...] = ()
    training: Mapping[str, Any] = field(default_factory=dict)
    constants: Mapping[str, Any] = field(default_factory=dict)
    goal_source: str = DEFAULT_GOAL_SOURCE
    mode_calibration: ModeCalibration | None = None
    spread: SpreadCalibration | None = None
    parity: Mapping[str, Any] = field(default_factory=dict)
    compiled: Mapping[str, Any] | None = None

    @property
    def window_steps(self) -> int | None:
        """Window positions at 0.1 s the graph reads (its contract's; None: not stated)."""
        steps = self.contract.get("window_steps")
        return steps if isinstance(steps, int) else None

    @classmethod
    def from_json(cls, data: Any, where: str = "model card") -> ModelCard:
        """The card of a parsed JSON object.

        Raises:
            ModelCardError: naming the first field that is missing or of the wrong type.
        """
        if not isinstance(data, Mapping):
            raise ModelCardError(f"{where}: not a JSON object")
        values: dict[str, Any] = {}
        for spec in fields(cls):
            if spec.name not in data:
                continue
            value = data[spec.name]
            try:
                values[spec.name] = _typed(spec.name, value)
            except (KeyError, TypeError, ValueError) as error:
                raise ModelCardError(f"{where}: {spec.name}: {error}") from error
        for required in ("onnx_sha256", "contract"):
            if required not in values:
                raise ModelCardError(f"{where}: {required}: missing")
        return cls(**values)

    @classmethod
    def read(cls, path: Path) -> ModelCard:
        """The card at ``path``.

        Raises:
            ModelCardError: no such file, not JSON, or a bad field.
        """
        if not Path(path).is_file():
            raise ModelCardError(f"model card: no such file: {path}")
        try:
            data = json.loads(Path(path).read_text())
        except json.JSONDecodeError as error:
            raise ModelCardError(f"model card {path}: not JSON: {error}") from error
        return cls.from_json(data, f"model card {path}")

    def to_json(self) -> dict[str, Any]:
        """The card as JSON-ready data, its fields in order (what :meth:`write` writes)."""
        out: dict[str, Any] = {}
        for spec in fields(self):
            value = getattr(self, spec.name)
            if spec.name == "compiled" and value is None:
                continue  # a card without buckets has no such key
            if isinstance(value, ModeCalibration | SpreadCalibration):
                value = value.to_dict()
            elif isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, Mapping):
                value = dict(value)
            out[spec.name] = value
        return out

    def write(self, path: Path) -> Path:
        """Write the card to ``path``; returns it."""
        Path(path).write_text(json.dumps(self.to_json(), indent=2) + "\n")
        return Path(path)


def _typed(name: str, value: Any) -> Any:
    """A card field's JSON value as the field's type (raises what the check finds)."""
    if name == "mode_calibration":
        return None if value is None else ModeCalibration.from_dict(value)
    if name == "spread":
        if value is not None and not isinstance(value, Mapping):
            raise TypeError("expected an object or null")
        return None if value is None else SpreadCalibration.from_dict(value)
    if name == "compiled":
        if value is not None and not isinstance(value, Mapping):
            raise TypeError("expected an object or null")
        return value
    if name in ("contract", "training", "constants", "parity"):
        if not isinstance(value, Mapping):
            raise TypeError("expected an object")
        return value
    if name == "training_scenes":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise TypeError("expected a list of scene names")
        return tuple(value)
    if name in ("opset", "nodes", "evaluate_every"):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise TypeError(f"expected a non-negative integer, got {value!r}")
        if name == "evaluate_every" and value < 1:
            raise ValueError("at least 1")
        return value
    if name == "network_update_s":
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise TypeError(f"expected a positive number, got {value!r}")
        return float(value)
    if name == "goal_source" and value not in GOAL_SOURCES:
        raise ValueError(f"{value!r}, expected one of {', '.join(GOAL_SOURCES)}")
    if not isinstance(value, str):
        raise TypeError(f"expected a string, got {value!r}")
    return value
