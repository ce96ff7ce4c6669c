"""Export the whole SFMGNet rollout to ONE ONNX graph: features, the four modules, the
recombination and the 48-step integration are traced from the very code training and the torch
predictor run (``sfmgnet.nn.rollout.network_rollout``); nothing is re-implemented here.

The graph's input/output contract lives in :mod:`sfmgnet.engine_contract` (torch-free), so the
engine and the service read the same names and shapes this module writes.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import torch
from torch import Tensor, nn

import sfmgnet
from sfmgnet.config import SFMGParams
from sfmgnet.contract import GOAL_DISTANCE_M, SIM_STEP_S
from sfmgnet.engine_contract import (
    DYNAMIC_AXES,
    HORIZON_STEPS,
    INPUT_NAMES,
    OUTPUT_NAMES,
    OUTPUT_STEP_S,
    WINDOW_STEPS,
    contract_description,
)
from sfmgnet.model_card import ModelCard
from sfmgnet.nn.rollout import RolloutNetwork, network_rollout
from sfmgnet.physics.forces import Obstacles

#: ONNX opset of the exported graph.
OPSET = 17


class RolloutGraph(nn.Module):
    """The exported function: (window, agent_mask, goal, group_id, segments, segment_mask,
    circles, circle_mask, module_mask, plan, plan_mask, noise_history) → (positions,
    velocities, forces, noise_sums, noise_ratio).

    ``evaluate_every``: internal 0.1 s steps per network evaluation (see
    :func:`sfmgnet.nn.rollout.network_rollout`); a graph's card records it.
    """

    def __init__(self, net: RolloutNetwork, params: SFMGParams | None = None,
                 evaluate_every: int = 1) -> None:
        super().__init__()
        self.net = net.eval()
        self.params = params or SFMGParams()
        self.evaluate_every = evaluate_every

    def forward(self, window: Tensor, agent_mask: Tensor, goal: Tensor, group_id: Tensor,
                segments: Tensor, segment_mask: Tensor, circles: Tensor, circle_mask: Tensor,
                module_mask: Tensor, plan: Tensor, plan_mask: Tensor, noise_history: Tensor
                ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        result = network_rollout(self.net, window, agent_mask, goal, group_id,
                                 Obstacles(segments, segment_mask, circles, circle_mask),
                                 module_mask, self.params,
                                 evaluate_every=self.evaluate_every, plan=plan,
                                 plan_mask=plan_mask, noise_history=noise_history)
        noise_sums, noise_ratio = self.net.noise_estimate(window, noise_history)
        return result.positions, result.velocities, result.forces, noise_sums, noise_ratio


def example_inputs(n_scenes: int, n_agents: int, n_segments: int, n_circles: int,
                   seed: int = 0, window_steps: int = WINDOW_STEPS) -> dict[str, np.ndarray]:
    """A random but plausible batch in the graph's input format: walkers at 0.5–1.8 m/s in a
    10 m square, a third of them in groups, random walls and pillars; windows of
    ``window_steps`` positions at 0.1 s with 1 cm of noise."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-5, 5, (n_scenes, n_agents, 1, 2))
    speed = rng.uniform(0.5, 1.8, (n_scenes, n_agents, 1, 1))
    angle = rng.uniform(-np.pi, np.pi, (n_scenes, n_agents, 1, 1))
    heading = np.concatenate([np.cos(angle), np.sin(angle)], axis=-1)
    t = (np.arange(window_steps) * SIM_STEP_S)[None, None, :, None]
    window = start + speed * heading * t + rng.normal(0, 0.01, (n_scenes, n_agents,
                                                                 window_steps, 2))
    goal = window[:, :, -1] + GOAL_DISTANCE_M * heading[:, :, 0]
    group_id = np.where(rng.random((n_scenes, n_agents)) < 0.33,
                        rng.integers(0, 3, (n_scenes, n_agents)), -1)
    segments = rng.uniform(-8, 8, (n_scenes, n_segments, 2, 2))
    circles = np.concatenate([rng.uniform(-8, 8, (n_scenes, n_circles, 2)),
                              rng.uniform(0.1, 0.8, (n_scenes, n_circles, 1))], axis=-1)
    agent_mask = np.ones((n_scenes, n_agents), dtype=bool)
    if n_agents > 1:  # some padding
        agent_mask[:, -1] = rng.random(n_scenes) < 0.7
    # A fifth of the agents follow a plan: a turn at their own speed from where they are.
    turn = angle + rng.uniform(-1.0, 1.0, angle.shape) * np.linspace(0, 1, HORIZON_STEPS)[
        None, None, :, None]
    steps = np.concatenate([np.cos(turn), np.sin(turn)], axis=-1) * speed * OUTPUT_STEP_S
    plan = window[:, :, -1:] + np.cumsum(steps, axis=2)
    return {
        "window": window.astype(np.float64),
        "agent_mask": agent_mask,
        "goal": goal.astype(np.float64),
        "group_id": group_id.astype(np.int64),
        "segments": segments.astype(np.float64),
        "segment_mask": rng.random((n_scenes, n_segments)) < 0.9,
        "circles": circles.astype(np.float64),
        "circle_mask": rng.random((n_scenes, n_circles)) < 0.9,
        "module_mask": np.ones(4, dtype=np.float64),
        "plan": plan.astype(np.float64),
        "plan_mask": rng.random((n_scenes, n_agents)) < 0.2,
        # Sums of an earlier snapshot or none: about what a few walkers' tracks give.
        "noise_history": np.where(rng.random((n_scenes, 1)) < 0.5, 0.0,
                                  rng.uniform(0.0, 0.05, (n_scenes, 1)) * [1.0, -0.2]),
    }


def graph_for_card(card: ModelCard) -> RolloutGraph:
    """The torch reference of an exported graph, from its model card (weights and rate)."""
    from sfmgnet.nn.weights import load_network

    return RolloutGraph(load_network(Path(card.weights)), evaluate_every=card.evaluate_every)


def torch_outputs(graph: RolloutGraph, inputs: dict[str, np.ndarray]
                  ) -> tuple[np.ndarray, ...]:
    """The torch model's outputs on graph-format inputs (the parity reference)."""
    with torch.no_grad():
        outputs = graph(*(torch.from_numpy(inputs[name]) for name in INPUT_NAMES))
    return tuple(o.numpy() for o in outputs)  # type: ignore[return-value]


def trace_rollout(graph: RolloutGraph, out: Path) -> None:
    """Trace ``graph`` into the ONNX file ``out`` with the contract's dynamic axes, in the
    dtype of its parameters (double as shipped; float32 for a float32 copy)."""
    dtype = next(graph.parameters()).dtype
    example = example_inputs(2, 5, 3, 1, window_steps=graph.net.window_steps)
    arguments = tuple(torch.from_numpy(example[n]).to(dtype) if example[n].dtype == np.float64
                      else torch.from_numpy(example[n]) for n in INPUT_NAMES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # tracer warnings on shape-constant Python ints
        torch.onnx.export(graph, arguments, str(out), dynamo=False, opset_version=OPSET,
                          input_names=list(INPUT_NAMES), output_names=list(OUTPUT_NAMES),
                          dynamic_axes=DYNAMIC_AXES, do_constant_folding=True)


def export_rollout(weights: Path, out: Path, card: dict[str, Any] | None = None,
                   evaluate_every: int = 1) -> dict[str, Any]:
    """Export the weights at ``weights`` to ``out`` with the graph metadata; returns it.

    Args:
        card: the training card (``sfmgnet.train.json``) whose data hash and metrics go into the
            metadata, if known.
        evaluate_every: internal steps per network evaluation (1 = every 0.1 s, as trained;
            4 = once per 0.4 s output step).
    """
    from sfmgnet.nn.weights import load_network

    net = load_network(weights)
    out.parent.mkdir(parents=True, exist_ok=True)
    trace_rollout(RolloutGraph(net, evaluate_every=evaluate_every), out)
    model = onnx.load(str(out))
    card = card or {}
    metadata = {
        "model": "sfmgnet",
        "version": sfmgnet.__version__,
        "weights_sha256": hashlib.sha256(weights.read_bytes()).hexdigest(),
        "training_data_sha256": card.get("training_data", {}).get("content_sha256", "unknown"),
        "dt_s": str(SIM_STEP_S),
        "output_step_s": str(OUTPUT_STEP_S),
        "horizon_steps": str(HORIZON_STEPS),
        "window_steps": str(net.window_steps),
        "architecture": net.architecture,
        "evaluate_every": str(evaluate_every),
        "network_update_s": str(round(evaluate_every * SIM_STEP_S, 6)),
        "input_contract": json.dumps(contract_description(net.window_steps)),
    }
    onnx.helper.set_model_props(model, metadata)
    model.producer_name = "sfmgnet"
    model.doc_string = (f"SFMGNet rollout ({net.architecture}): features, modules, "
                        "recombination and 48 steps of "
                        f"0.1 s integration in one graph, the network evaluated every "
                        f"{metadata['network_update_s']} s.")
    onnx.save(model, str(out))
    metadata["nodes"] = len(model.graph.node)
    return metadata
