"""The exported rollout graph's inputs and outputs (stdlib only: the exporter, the engine and
the service all read this one definition).

Shapes use the axis letters of :mod:`sfmgnet.contract`; S, A, M and C are dynamic. A = 1,
fewer than nine neighbours, M = C = 0, one group holding everyone and a group of one are all
valid inputs; so is a plan_mask of all False (no plans: the one graph serves both), and a
noise_history of zeros (a stateless request: the scene's own tracks alone).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

from sfmgnet.contract import (
    ANNOTATION_STEP_S,
    HORIZON_STEPS,
    MODULE_NAMES,
    PREDICTED_FORCES,
    SIM_STEP_S,
)

#: Positions in the observation window (n) at ``SIM_STEP_S`` of the paper's synthetic-trained
#: model (0.9 s); a graph's own n is its card's ``contract.window_steps`` (the real-data model
#: reads 29: the whole 2.8 s observed track).
WINDOW_STEPS: Final = 10
#: Step of the returned horizon [s].
OUTPUT_STEP_S: Final = ANNOTATION_STEP_S

#: name → (shape, dtype, meaning), in the graph's input order.
INPUTS: Final = {
    "window": ("S, A, n, 2", "float64",
               f"last n positions of each agent at {SIM_STEP_S} s steps, the last one now [m]"),
    "agent_mask": ("S, A", "bool", "True for real agents, False for padding"),
    "goal": ("S, A, 2", "float64", "goal point of each agent [m]"),
    "group_id": ("S, A", "int64", "group of each agent within its scene, -1 for none"),
    "segments": ("S, M, 2, 2", "float64", "wall segments, two end points each [m]"),
    "segment_mask": ("S, M", "bool", "True for real segments"),
    "circles": ("S, C, 3", "float64", "round obstacles (x, y, radius) [m]"),
    "circle_mask": ("S, C", "bool", "True for real circles"),
    "module_mask": (str(len(MODULE_NAMES)), "float64",
                    f"1/0 per module: {', '.join(MODULE_NAMES)}"),
    "plan": (f"S, A, {HORIZON_STEPS}, 2", "float64",
             f"known future positions every {ANNOTATION_STEP_S} s of the agents of plan_mask "
             "(a robot's own plan) [m]; any value elsewhere"),
    "plan_mask": ("S, A", "bool", "True for agents that move along their plan instead of "
                                  "being predicted"),
    "noise_history": ("S, 2", "float64",
                      "second-difference sums (lag 0, lag 1) of 2.8 s tracks seen before this "
                      "scene (earlier noise_sums), pooled into the velocity filter's noise "
                      "ratio; zeros for none [m²]"),
}
#: name → (shape, dtype, meaning), in the graph's output order.
OUTPUTS: Final = {
    "positions": (f"S, A, {HORIZON_STEPS}, 2", "float64",
                  f"predicted positions every {OUTPUT_STEP_S} s [m]"),
    "velocities": (f"S, A, {HORIZON_STEPS}, 2", "float64",
                   "velocities at the same instants [m/s]"),
    "forces": (f"S, A, {HORIZON_STEPS}, {len(PREDICTED_FORCES)}, 2", "float64",
               f"accelerations {', '.join(PREDICTED_FORCES)} at the start of each step [m/s²]"),
    "noise_sums": ("S, 2", "float64",
                   "the scene's own second-difference sums (lag 0, lag 1) over its agents' "
                   "observed tracks, to pool into a later scene's noise_history [m²]"),
    "noise_ratio": ("S", "float64",
                    "the noise ratio λ = σ²/q the velocity filter used (0 for a graph "
                    "without one)"),
}
INPUT_NAMES: Final = tuple(INPUTS)
OUTPUT_NAMES: Final = tuple(OUTPUTS)

#: Dynamic axes of every input and output, as torch.onnx.export takes them.
DYNAMIC_AXES: Final = {
    **{name: {0: "S", 1: "A"} for name in ("window", "agent_mask", "goal", "group_id",
                                           "plan", "plan_mask", "positions", "velocities",
                                           "forces")},
    "noise_history": {0: "S"}, "noise_sums": {0: "S"}, "noise_ratio": {0: "S"},
    "segments": {0: "S", 1: "M"}, "segment_mask": {0: "S", 1: "M"},
    "circles": {0: "S", 1: "C"}, "circle_mask": {0: "S", 1: "C"},
}


def fixed_shape(shape: str, sizes: Mapping[str, int]) -> list[int]:
    """A shape of ``INPUTS``/``OUTPUTS`` (e.g. "S, A, n, 2") with its letters given sizes."""
    return [int(axis) if axis.isdigit() else sizes[axis] for axis in shape.split(", ")]


def contract_description(window_steps: int = WINDOW_STEPS) -> dict[str, object]:
    """The contract of a graph whose window holds ``window_steps`` positions, as JSON-ready
    data (stored in the graph's metadata and the model card)."""
    return {
        "inputs": {k: {"shape": s, "dtype": d, "meaning": m} for k, (s, d, m) in INPUTS.items()},
        "outputs": {k: {"shape": s, "dtype": d, "meaning": m}
                    for k, (s, d, m) in OUTPUTS.items()},
        "dt_s": SIM_STEP_S,
        "output_step_s": OUTPUT_STEP_S,
        "horizon_steps": HORIZON_STEPS,
        "window_steps": window_steps,
        "forces": list(PREDICTED_FORCES),
    }
