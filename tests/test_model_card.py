"""The typed model card: the shipped cards read and write back exactly, a bad field is named at
load, and readers get typed fields."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from sfmgnet.contract import DEFAULT_GOAL_SOURCE
from sfmgnet.engine_contract import contract_description
from sfmgnet.goals.modes import ModeCalibration
from sfmgnet.model_card import ModelCard, ModelCardError


@pytest.mark.parametrize("name", ["sfmgnet.json", "sfmgnet-fast.json"])
def test_the_shipped_cards_round_trip_exactly(name, tmp_path):
    path = Path("models") / name
    card = ModelCard.read(path)
    assert card.to_json() == json.loads(path.read_text())
    assert isinstance(card.mode_calibration, ModeCalibration)
    assert card.window_steps == card.contract["window_steps"] == 29
    assert card.compiled is not None and card.training_scenes
    copy = card.write(tmp_path / name)
    assert copy.read_text() == path.read_text()
    with pytest.raises(dataclasses.FrozenInstanceError):
        card.goal_source = "imm"  # type: ignore[misc]


def test_a_minimal_card_takes_the_defaults():
    card = ModelCard.from_json({"onnx_sha256": "ab", "contract": contract_description()})
    assert card.goal_source == DEFAULT_GOAL_SOURCE and card.mode_calibration is None
    assert card.evaluate_every == 1 and card.training_scenes == () and card.compiled is None
    assert "compiled" not in card.to_json()


@pytest.mark.parametrize(("field", "value", "reason"), [
    ("goal_source", "compass", "'compass', expected one of imm, heading, heading3"),
    ("nodes", "many", "expected a non-negative integer"),
    ("evaluate_every", 0, "at least 1"),
    ("training_scenes", [1], "expected a list of scene names"),
    ("contract", [], "expected an object"),
    ("mode_calibration", {"rank_logits": []}, ""),
    ("spread", [], "expected an object or null"),
    ("spread", {"along": [[0.1] * 4] * 12, "across": [[-1.0] * 4] * 12}, "across must be"),
    ("onnx_sha256", None, "expected a string"),
])
def test_a_bad_field_is_a_card_error_naming_it(field, value, reason):
    data = {"onnx_sha256": "ab", "contract": contract_description(), field: value}
    with pytest.raises(ModelCardError, match=f"^model card: {field}: .*{reason}"):
        ModelCard.from_json(data)


def test_a_card_without_its_hash_or_contract_is_refused(tmp_path):
    with pytest.raises(ModelCardError, match="onnx_sha256: missing"):
        ModelCard.from_json({"contract": {}})
    (tmp_path / "x.json").write_text("[1, 2")
    with pytest.raises(ModelCardError, match="not JSON"):
        ModelCard.read(tmp_path / "x.json")
    with pytest.raises(ModelCardError, match="no such file"):
        ModelCard.read(tmp_path / "none.json")
