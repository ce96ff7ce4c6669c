"""The exported rollout: one graph, parity with torch, the card check, and an engine that
batches without changing any scene's result and never imports torch."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch

from model_export.onnx_export import RolloutGraph, example_inputs, export_rollout, torch_outputs
from model_export.parity import compare, random_batches
from sfmgnet.engine import Engine, ModelCardError, SceneInput, card_path_for, file_sha256
from sfmgnet.engine_contract import INPUT_NAMES, contract_description
from sfmgnet.nn.modules import SFMGNet

SHIPPED_WEIGHTS = Path("models/sfmgnet.pt")
SHIPPED_ONNX = Path("models/sfmgnet.onnx")
#: The faster graph: the network evaluated once per 0.4 s output step.
SHIPPED_FAST_ONNX = Path("models/sfmgnet-fast.onnx")


def write_card(onnx_path: Path) -> None:
    card = {"onnx_sha256": file_sha256(onnx_path), "contract": contract_description()}
    card_path_for(onnx_path).write_text(json.dumps(card))


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    """Random (untrained) weights exported through the real export path."""
    folder = tmp_path_factory.mktemp("export")
    torch.manual_seed(3)
    weights = folder / "net.pt"
    torch.save(SFMGNet().state_dict(), weights)
    out = folder / "net.onnx"
    metadata = export_rollout(weights, out, {"training_data": {"content_sha256": "abc"}})
    write_card(out)
    return weights, out, metadata


def test_one_graph_with_metadata(exported):
    _, out, metadata = exported
    model = onnx.load(str(out))
    props = {p.key: p.value for p in model.metadata_props}
    assert props["training_data_sha256"] == "abc"
    assert props["horizon_steps"] == "12" and props["dt_s"] == "0.1"
    assert json.loads(props["input_contract"]) == contract_description()
    assert [i.name for i in model.graph.input] == list(INPUT_NAMES)
    assert metadata["nodes"] == len(model.graph.node)


@pytest.mark.slow
def test_parity_with_torch_on_random_scenes_and_edge_cases(exported):
    weights, out, _ = exported
    from sfmgnet.nn.weights import load_network

    graph = RolloutGraph(load_network(weights))
    engine = Engine(out, warm_up=False)
    # random_batches starts with A = 1, A = 2 without obstacles (M = C = 0), then mixed shapes;
    # some batches put everyone in one group or switch modules off.
    result = compare(graph, engine, random_batches(60, seed=1, scenes_per_batch=6))
    assert result["scenes"] == 60
    assert result["positions_m"] <= 1e-4 and result["forces_mps2"] <= 1e-4, result
    # A group of one (the only member of group 5) is valid and gets no group force.
    batch = example_inputs(1, 3, 0, 0)
    batch["group_id"][:] = [5, -1, -1]
    positions, _, forces, *_ = engine.run_padded(batch)
    assert np.isfinite(positions).all()
    assert np.all(forces[0, 0, :, 3] == 0)
    np.testing.assert_allclose(positions, torch_outputs(graph, batch)[0], atol=1e-9)


def test_the_engine_refuses_a_model_its_card_does_not_name(exported, tmp_path):
    _, out, _ = exported
    copy = tmp_path / "net.onnx"
    copy.write_bytes(out.read_bytes() + b"\0")  # a different file
    card_path_for(copy).write_text(card_path_for(out).read_text())
    with pytest.raises(ModelCardError, match="sha256"):
        Engine(copy)
    card_path_for(copy).unlink()
    with pytest.raises(ModelCardError, match="no such file"):
        Engine(copy)
    with pytest.raises(FileNotFoundError):
        Engine(tmp_path / "missing.onnx")


def test_batching_and_padding_do_not_change_a_scene(exported):
    _, out, _ = exported
    engine = Engine(out, max_batch_agents=64)
    rng = np.random.default_rng(0)
    scenes = []
    for n_agents, n_segments in ((1, 0), (7, 2), (3, 1), (12, 0), (7, 0)):
        window = np.cumsum(rng.normal(0.1, 0.05, (n_agents, 10, 2)), axis=1) + rng.uniform(
            -3, 3, (n_agents, 1, 2))
        segments = rng.uniform(-5, 5, (n_segments, 2, 2)) if n_segments else None
        groups = np.where(np.arange(n_agents) < 2, 0, -1)
        scenes.append(SceneInput(window, window[:, -1] + 4.0, groups, segments))
    together = engine.predict(scenes)
    for scene, joint in zip(scenes, together, strict=True):
        alone = engine.predict([scene])[0]
        assert joint.positions.shape == (scene.n_agents, 12, 2)
        # Only the float32 acos (see rotation_into_view) may round differently per shape.
        np.testing.assert_allclose(joint.positions, alone.positions, atol=1e-6)
        np.testing.assert_allclose(joint.forces, alone.forces, atol=1e-6)
    with pytest.raises(ValueError, match=r"scenes\[0\]\.goal"):
        engine.predict([SceneInput(scenes[1].window, np.zeros((2, 2)))])


def test_importing_the_engine_does_not_import_torch():
    code = ("import sys, sfmgnet.engine, sfmgnet.goals.tracker; "
            "assert 'torch' not in sys.modules, 'torch was imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.slow
def test_a_graph_evaluating_the_network_every_fourth_step_matches_torch(exported, tmp_path):
    weights, _, _ = exported
    out = tmp_path / "fast.onnx"
    metadata = export_rollout(weights, out, evaluate_every=4)
    write_card(out)
    assert metadata["evaluate_every"] == "4" and metadata["network_update_s"] == "0.4"
    from sfmgnet.nn.weights import load_network

    fast = compare(RolloutGraph(load_network(weights), evaluate_every=4), Engine(out),
                   random_batches(20, seed=2, scenes_per_batch=5))
    assert fast["positions_m"] <= 1e-4 and fast["forces_mps2"] <= 1e-4, fast
    # A quarter of the network evaluations: far fewer nodes than the every-step graph.
    assert metadata["nodes"] < 0.5 * exported[2]["nodes"]


@pytest.mark.parametrize(("shipped", "evaluate_every"),
                         [(SHIPPED_ONNX, 1), (SHIPPED_FAST_ONNX, 4)])
def test_the_shipped_onnx_is_the_shipped_weights(shipped: Path, evaluate_every: int):
    card = json.loads(card_path_for(shipped).read_text())
    assert card["evaluate_every"] == evaluate_every
    assert card["network_update_s"] == pytest.approx(0.1 * evaluate_every)
    assert card["weights_sha256"] == file_sha256(SHIPPED_WEIGHTS)
    assert card["parity"]["random"]["scenes"] >= 1000
    # sfmgnet export's criteria: positions and noise sums to 1e-4; forces to 1e-4 in ONNX
    # Runtime and 1e-2 compiled (a force jumps where the nearest obstacle point does).
    for name, row in card["parity"].items():
        assert max(row["positions_m"], row["noise_sums_m2"]) <= 1e-4, (name, row)
        assert row["forces_mps2"] <= (1e-2 if name.endswith("_compiled") else 1e-4), (name, row)
    engine = Engine(shipped)
    assert engine.ready and engine.sha256 == card["onnx_sha256"]


@pytest.mark.slow
def test_parallel_calls_give_the_same_predictions_and_errors_name_the_callers_index(exported):
    _, out, _ = exported
    rng = np.random.default_rng(5)
    scenes = []
    for n_agents in rng.integers(1, 30, 40):
        window = np.cumsum(rng.normal(0.1, 0.05, (n_agents, 10, 2)), axis=1)
        scenes.append(SceneInput(window, window[:, -1] + 4.0))
    serial = Engine(out, parallel_calls=1, warm_up=False).predict(scenes)
    parallel_engine = Engine(out, parallel_calls=2, max_batch_agents=128, warm_up=False)
    parallel = parallel_engine.predict(scenes)
    for one, other in zip(serial, parallel, strict=True):
        np.testing.assert_allclose(one.positions, other.positions, atol=1e-6)
    wrong_goal = np.zeros((scenes[3].n_agents + 1, 2))
    bad = [*scenes[:3], SceneInput(scenes[3].window, wrong_goal), *scenes[4:]]
    with pytest.raises(ValueError, match=r"scenes\[3\]\.goal"):
        parallel_engine.predict(bad)
