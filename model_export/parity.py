"""ONNX Runtime against torch on the same inputs: random scenes and every window of a real
scene. The numbers go into the model card."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from model_export.onnx_export import RolloutGraph, example_inputs, torch_outputs
from sfmgnet.engine import Engine
from sfmgnet.engine_contract import WINDOW_STEPS


def compare(graph: RolloutGraph, engine: Engine, batches: Iterable[dict[str, np.ndarray]]
            ) -> dict[str, Any]:
    """Largest |ORT − torch| over real agents of every batch: positions [m], velocities
    [m/s], forces [m/s²]; and over every scene: the noise sums [m²] and ratio."""
    worst = {"positions_m": 0.0, "velocities_mps": 0.0, "forces_mps2": 0.0,
             "noise_sums_m2": 0.0, "noise_ratio": 0.0}
    scenes = agents = 0
    for batch in batches:
        reference = torch_outputs(graph, batch)
        outputs = engine.run_padded(batch)
        real = batch["agent_mask"]
        for key, ref, out in zip(worst, reference, outputs, strict=True):
            per_agent = key not in ("noise_sums_m2", "noise_ratio")
            if real.any():
                difference = ref[real] - out[real] if per_agent else ref - out
                worst[key] = max(worst[key], float(np.abs(difference).max()))
        scenes += real.shape[0]
        agents += int(real.sum())
    return {**worst, "scenes": scenes, "agents": agents}


def random_batches(n_scenes: int, seed: int = 0, scenes_per_batch: int = 20,
                   window_steps: int = WINDOW_STEPS) -> Iterable[dict[str, np.ndarray]]:
    """``n_scenes`` random scenes in batches of varied shape: A from 1 to 40, M from 0 to 6,
    C from 0 to 3 (A = 1 and M = C = 0 included), some with everyone in one group."""
    rng = np.random.default_rng(seed)
    shapes = [(1, 0, 0), (2, 0, 0), (5, 3, 0), (12, 0, 2)]
    done = 0
    while done < n_scenes:
        count = min(scenes_per_batch, n_scenes - done)
        a, m, c = shapes.pop(0) if shapes else (int(rng.integers(1, 41)), int(rng.integers(0, 7)),
                                                int(rng.integers(0, 4)))
        batch = example_inputs(count, a, m, c, seed=int(rng.integers(1 << 31)),
                               window_steps=window_steps)
        if rng.random() < 0.2:
            batch["group_id"][:] = 0  # all agents of each scene in one group
        if rng.random() < 0.2:
            batch["module_mask"] = rng.integers(0, 2, 4).astype(np.float64)
        yield batch
        done += count

