"""The model card of an exported graph, built in one place: what the export writes beside the
``.onnx`` (hashes, the input contract, training scenes and constants, the goal source, parity),
as the typed :class:`~sfmgnet.model_card.ModelCard` the engine and ``GET /v1/model`` read
back."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from model_export.onnx_export import OPSET, RolloutGraph, export_rollout
from model_export.parity import compare, random_batches
from sfmgnet.config import GoalConfig
from sfmgnet.contract import DEFAULT_GOAL_SOURCE
from sfmgnet.engine import Engine, file_sha256
from sfmgnet.engine_batching import input_chunks
from sfmgnet.engine_contract import contract_description
from sfmgnet.evaluate.graph_predictor import network_inputs
from sfmgnet.evaluate.modes import load_mode_calibration, modes_path_for
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.goals.modes import ModeCalibration
from sfmgnet.model_card import ModelCard, card_path_for
from sfmgnet.nn.rollout import RolloutNetwork
from sfmgnet.nn.weights import load_network, training_card
from sfmgnet.uncertainty import SpreadCalibration, load_spread_calibration, spread_path_for


@dataclass(frozen=True)
class ParityCheck:
    """What the export checks ONNX Runtime against torch on.

    Attributes:
        random_scenes: random scenes of varied shape; seed: their seed.
        real: a real scene's name and every window of it, or None.
    """

    random_scenes: int = 1000
    seed: int = 0
    real: tuple[str, WindowBatch] | None = None
    #: Random single scenes, and the real scene's first entries one at a time, run on the
    #: compiled path (when buckets are compiled).
    compiled_scenes: int = 200


def model_card(net: RolloutNetwork, onnx_path: Path, weights: Path, metadata: dict[str, Any],
               training: dict[str, Any], evaluate_every: int, goal_source: str
               ) -> ModelCard:
    """The card of the graph at ``onnx_path`` exported from ``weights`` (parity still empty).

    Args:
        metadata: what :func:`model_export.onnx_export.export_rollout` returned.
        training: the weights' training card (``<weights>.train.json``; {} if none).
    """
    return ModelCard(
        model="sfmgnet",
        architecture=net.architecture,
        version=metadata["version"],
        onnx=onnx_path.name,
        onnx_sha256=file_sha256(onnx_path),
        weights=str(weights),
        weights_sha256=metadata["weights_sha256"],
        training_data_sha256=metadata["training_data_sha256"],
        opset=OPSET,
        nodes=metadata["nodes"],
        evaluate_every=evaluate_every,
        network_update_s=float(metadata["network_update_s"]),
        contract=contract_description(net.window_steps),
        training_scenes=tuple(training.get("training_scenes", [])),
        training=({name: {k: v for k, v in row.items() if k.endswith("mse")}
                   for name, row in training.get("stages", {}).items()}
                  if "stages" in training else training.get("validation", {})),
        constants=training.get("constants", {}),
        goal_source=goal_source,
        mode_calibration=mode_calibration_of(weights),
        spread=spread_of(weights),
    )


def mode_calibration_of(weights: Path) -> ModeCalibration | None:
    """The weights' mode calibration (``<weights>.modes.json``, from ``sfmgnet
    calibrate-modes``); None if there is none."""
    path = modes_path_for(weights)
    return load_mode_calibration(path) if path.is_file() else None


def spread_of(weights: Path) -> SpreadCalibration | None:
    """The weights' spread calibration (``<weights>.spread.json``, from ``sfmgnet
    calibrate-spread``); None if there is none."""
    path = spread_path_for(weights)
    return load_spread_calibration(path) if path.is_file() else None


def write_card(onnx_path: Path, card: ModelCard) -> Path:
    """Write ``card`` beside the graph (``<name>.json``); returns its path."""
    return card.write(card_path_for(onnx_path))


def export_with_card(weights: Path, out: Path, evaluate_every: int = 1,
                     goal_source: str | None = None, parity: ParityCheck | None = None,
                     compile_agents: Sequence[int] = ()) -> tuple[ModelCard, Path]:
    """Export ``weights`` to ``out``, write its card, check parity and record it in the card.

    Args:
        goal_source: the goal direction the card names (the service uses it) and the real
            scene's parity is run with; default: the training card's.
        compile_agents: also compile the graph into these fixed-shape buckets
            (model_export/compile.py) and check the compiled path's parity too.

    Returns:
        (card, card path). The caller decides what parity is good enough.

    Raises:
        ValueError: the weights cannot be exported (see ``export_rollout``).
    """
    parity = parity or ParityCheck()
    training = training_card(weights)
    goal_source = goal_source or training.get("goal_source", DEFAULT_GOAL_SOURCE)
    metadata = export_rollout(weights, out, training, evaluate_every)
    net = load_network(weights)
    card = model_card(net, out, weights, metadata, training, evaluate_every, goal_source)
    if compile_agents:
        from model_export.compile import compile_buckets

        card = dataclasses.replace(card, compiled=compile_buckets(out, net.window_steps,
                                                                  compile_agents))
    path = write_card(out, card)  # the engine reads it to load the graph
    engine = Engine(out, warm_up=False)
    graph = RolloutGraph(net, evaluate_every=evaluate_every)
    results = {"random": compare(graph, engine, random_batches(
        parity.random_scenes, parity.seed, window_steps=net.window_steps))}
    if compile_agents:
        if not engine.compiled.available:
            raise ValueError(f"compiled buckets do not load: {engine.compiled.reason}")
        before = engine.path_calls["compiled"]
        results["random_compiled"] = compare(graph, engine, random_batches(
            parity.compiled_scenes, parity.seed + 1, scenes_per_batch=1,
            window_steps=net.window_steps))
        results["random_compiled"]["compiled_calls"] = engine.path_calls["compiled"] - before
    if parity.real is not None:
        name, windows = parity.real
        inputs = network_inputs(windows, GoalConfig(), goal_source,
                                window_steps=net.window_steps)
        results[name] = {**compare(graph, engine, input_chunks(inputs, 256)),
                         "windows": windows.n_windows}
        if compile_agents:  # the same windows one at a time: the compiled path where they fit
            before = engine.path_calls["compiled"]
            first = {k: (v if k == "module_mask" else v[:parity.compiled_scenes])
                     for k, v in inputs.items()}
            results[f"{name}_compiled"] = {**compare(graph, engine, input_chunks(first, 1)),
                                           "compiled_calls": engine.path_calls["compiled"]
                                           - before}
    card = dataclasses.replace(card, parity=results)
    write_card(out, card)
    return card, path
