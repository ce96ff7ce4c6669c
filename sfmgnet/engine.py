"""The inference engine: the exported rollout graph in ONNX Runtime, for the service and for
``sfmgnet evaluate --predictors sfmgnet-onnx``. Importing this module never imports torch.

It loads the model and checks it against its card (file hash and input contract), sets the
thread counts, warms up, and pads and batches many scenes into few calls.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from sfmgnet.contract import HORIZON_STEPS, MODULE_NAMES, PREDICTED_FORCES
from sfmgnet.cpus import allowed_cpus, set_thread_cpus, usable_cpus
from sfmgnet.engine_batching import chunk_scenes
from sfmgnet.engine_compiled import CompiledRollout
from sfmgnet.engine_contract import (
    INPUT_NAMES,
    INPUTS,
    OUTPUT_NAMES,
    OUTPUTS,
    WINDOW_STEPS,
    contract_description,
    fixed_shape,
)
from sfmgnet.hashing import file_sha256
from sfmgnet.model_card import SHIPPED_MODEL, ModelCard, ModelCardError, card_path_for
from sfmgnet.onnx_session import optimized_session
from sfmgnet.uncertainty import position_covariance

logger = logging.getLogger(__name__)

__all__ = ["ALL_MODULES_ON", "Engine", "ModelCard", "ModelCardError", "SceneInput",
           "ScenePrediction", "card_path_for", "file_sha256"]
#: All four modules on.
ALL_MODULES_ON = (1.0,) * len(MODULE_NAMES)


@dataclass(frozen=True)
class SceneInput:
    """One scene in world coordinates [m].

    Attributes:
        window: (A, n, 2) each agent's last n positions at 0.1 s steps, the last "now" (n is
            the graph's ``Engine.window_steps``).
        goal: (A, 2) goal point of each agent.
        group_id: (A,) int group within the scene, −1 for none (None: nobody grouped).
        segments: (M, 2, 2) wall segments (None: none); circles: (C, 3) ``(x, y, r)``.
        plan: (A, 12, 2) known future positions every 0.4 s of the agents of ``plan_mask``
            (A,) bool, which follow it instead of being predicted (None: nobody).
        mode_copy: the scene is one of several futures (its agents head for a mode's goal):
            its covariances are the card's ``spread.mode_variance_scale`` times the single
            future's function.
        noise_history: (2,) second-difference sums [m²] of tracks seen before this scene
            (earlier predictions' ``noise_sums`` added up: a session's), pooled into the
            velocity filter's noise ratio (None: the scene's own tracks alone).
    """

    window: np.ndarray
    goal: np.ndarray
    group_id: np.ndarray | None = None
    segments: np.ndarray | None = None
    circles: np.ndarray | None = None
    plan: np.ndarray | None = None
    plan_mask: np.ndarray | None = None
    mode_copy: bool = False
    noise_history: np.ndarray | None = None

    @property
    def n_agents(self) -> int:
        return int(self.window.shape[0])


@dataclass(frozen=True)
class ScenePrediction:
    """positions (A, 12, 2) [m], velocities (A, 12, 2) [m/s] and forces (A, 12, 5, 2) [m/s²]
    in ``contract.PREDICTED_FORCES`` order, every 0.4 s; covariance (A, 12, 3) σxx, σxy, σyy
    of each position [m²] where the card has a spread (sfmgnet.uncertainty), else None;
    noise_sums (2,) the scene's own second-difference sums [m²] (what a session adds to the
    ``noise_history`` of its later scenes) and noise_ratio the velocity filter's λ (None: not
    computed by this caller)."""

    positions: np.ndarray
    velocities: np.ndarray
    forces: np.ndarray
    covariance: np.ndarray | None = None
    noise_sums: np.ndarray | None = None
    noise_ratio: float | None = None


def _check_scene(index: int, scene: SceneInput, window_steps: int) -> None:
    a = scene.n_agents
    expected = {"window": (a, window_steps, 2), "goal": (a, 2)}
    if scene.group_id is not None:
        expected["group_id"] = (a,)
    if (scene.plan is None) != (scene.plan_mask is None):
        raise ValueError(f"scenes[{index}]: plan and plan_mask come together")
    if scene.plan is not None:
        expected["plan"] = (a, HORIZON_STEPS, 2)
        expected["plan_mask"] = (a,)
    if scene.noise_history is not None:
        expected["noise_history"] = (2,)
    for name, shape in expected.items():
        value = np.asarray(getattr(scene, name))
        if value.shape != shape:
            raise ValueError(f"scenes[{index}].{name}: shape {value.shape}, expected {shape}")
    if a < 1:
        raise ValueError(f"scenes[{index}]: no agents")
    for name, tail in (("segments", (2, 2)), ("circles", (3,))):
        value = getattr(scene, name)
        if value is not None and np.asarray(value).shape[1:] != tail:
            raise ValueError(f"scenes[{index}].{name}: shape {np.asarray(value).shape}, "
                             f"expected (n, {', '.join(map(str, tail))})")


def _padded(scenes: Sequence[SceneInput], module_mask: Sequence[float]) -> dict[str, np.ndarray]:
    """Scenes (each checked by :func:`_check_scene`) stacked into one padded batch in the
    graph's input format."""
    n = len(scenes)
    a = max(s.n_agents for s in scenes)
    m = max((0 if s.segments is None else len(s.segments)) for s in scenes)
    c = max((0 if s.circles is None else len(s.circles)) for s in scenes)
    batch = {
        "window": np.zeros((n, a, scenes[0].window.shape[1], 2), np.float64),
        "agent_mask": np.zeros((n, a), bool),
        "goal": np.zeros((n, a, 2), np.float64),
        "group_id": np.full((n, a), -1, np.int64),
        "segments": np.zeros((n, m, 2, 2), np.float64),
        "segment_mask": np.zeros((n, m), bool),
        "circles": np.zeros((n, c, 3), np.float64),
        "circle_mask": np.zeros((n, c), bool),
        "module_mask": np.asarray(module_mask, np.float64),
        "plan": np.zeros((n, a, HORIZON_STEPS, 2), np.float64),
        "plan_mask": np.zeros((n, a), bool),
        "noise_history": np.zeros((n, 2), np.float64),
    }
    for i, scene in enumerate(scenes):
        k = scene.n_agents
        batch["window"][i, :k] = scene.window
        batch["agent_mask"][i, :k] = True
        batch["goal"][i, :k] = scene.goal
        if scene.group_id is not None:
            batch["group_id"][i, :k] = scene.group_id
        if scene.plan is not None and scene.plan_mask is not None:
            batch["plan"][i, :k] = scene.plan
            batch["plan_mask"][i, :k] = scene.plan_mask
        if scene.noise_history is not None:
            batch["noise_history"][i] = scene.noise_history
        if scene.segments is not None and len(scene.segments):
            batch["segments"][i, :len(scene.segments)] = scene.segments
            batch["segment_mask"][i, :len(scene.segments)] = True
        if scene.circles is not None and len(scene.circles):
            batch["circles"][i, :len(scene.circles)] = scene.circles
            batch["circle_mask"][i, :len(scene.circles)] = True
    return batch


#: Outputs with an agent axis (the others have one value per scene).
_PER_AGENT_OUTPUTS = frozenset(name for name, (shape, _, _) in OUTPUTS.items()
                               if shape.startswith("S, A"))
def _scene_size(scene: SceneInput) -> tuple[int, int, int]:
    """(agents, segments, circles) of ``scene``."""
    return (scene.n_agents, 0 if scene.segments is None else len(scene.segments),
            0 if scene.circles is None else len(scene.circles))


class Engine:
    """One ONNX Runtime session over the exported rollout.

    Args:
        model_path: the ``.onnx`` file; its card (``.json`` beside it) must name its sha256.
        threads: intra-op threads (1 gives the steadiest single-scene latency here).
        max_batch_agents: padded agents (S × A) per call when batching many scenes.
        warm_up: run two small batches at load so the first request is not the slow one.
        parallel_calls: calls of one :meth:`predict` run at once, each on its own thread (ONNX
            Runtime releases the GIL): a large batch is split into at least this many chunks.
            Default: the CPUs this process may use (affinity and container quota,
            :func:`usable_cpus`), at most 4. Several single-threaded calls beat one
            call with several intra-op threads here, whose per-node synchronisation costs more
            than these small kernels gain (docs/benchmarks.md).
        compiled: run a scene that fits one of the card's compiled buckets there
            (sfmgnet/engine_compiled.py); False: ONNX Runtime only.
    """

    def __init__(self, model_path: Path = SHIPPED_MODEL, threads: int = 1,
                 max_batch_agents: int = 2048, warm_up: bool = True,
                 parallel_calls: int | None = None, compiled: bool = True) -> None:
        model_path = Path(model_path)
        if not model_path.is_file():
            raise FileNotFoundError(f"model: no such file: {model_path} (run `sfmgnet export`)")
        card_path = card_path_for(model_path)
        #: The graph's card, checked once here (every field typed).
        self.card = ModelCard.read(card_path)
        digest = file_sha256(model_path)
        if self.card.onnx_sha256 != digest:
            raise ModelCardError(f"model card {card_path} names sha256 "
                                 f"{self.card.onnx_sha256}, but {model_path} has {digest}")
        #: Window positions at 0.1 s the graph reads.
        self.window_steps = self.card.window_steps or WINDOW_STEPS
        if self.card.contract != contract_description(self.window_steps):
            raise ModelCardError(f"model card {card_path}: its input contract differs from this "
                                 "code's (export the model again)")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        self.session = optimized_session(model_path, digest, options)
        names = tuple(i.name for i in self.session.get_inputs())
        if names != INPUT_NAMES:
            raise ModelCardError(f"model {model_path}: inputs {names}, expected {INPUT_NAMES}")
        self.model_path, self.sha256, self.threads = model_path, digest, threads
        self.max_batch_agents = max_batch_agents
        self.parallel_calls = max(1, parallel_calls or min(4, usable_cpus()))
        # The pool's threads run on every CPU this process had when the engine was made, even
        # if the thread that first hands them work was later pinned to one (service: the
        # engine worker); a new thread inherits its creator's CPU affinity on Linux.
        self._pool = (ThreadPoolExecutor(self.parallel_calls, thread_name_prefix="engine",
                                         initializer=set_thread_cpus,
                                         initargs=(allowed_cpus(),))
                      if self.parallel_calls > 1 else None)
        self.metadata = dict(self.session.get_modelmeta().custom_metadata_map)
        #: How this graph's modes get their probabilities (sfmgnet.goals.modes; None: none).
        self.mode_calibration = self.card.mode_calibration
        #: How each predicted position's covariance is computed (None: the card has none).
        self.spread = self.card.spread
        self.compiled = (CompiledRollout.load(self.card.compiled, model_path.parent,
                                              self.parallel_calls) if compiled
                         else CompiledRollout([], "turned off"))
        #: Calls of :meth:`run_padded` by the path that served them.
        self.path_calls = {"compiled": 0, "onnxruntime": 0}
        if self.compiled.available:
            largest = self.compiled.buckets[-1]
            logger.info("engine %s: one scene of up to %d agents, %d segments, %d circles runs "
                        "compiled (IREE, %s); everything else in ONNX Runtime", model_path.name,
                        largest.agents, largest.segments, largest.circles,
                        (self.card.compiled or {})["target"]["cpu"])
        else:
            logger.info("engine %s: ONNX Runtime only (%s)", model_path.name,
                        self.compiled.reason)
        self.ready = False
        if warm_up:
            self.warm_up()

    def warm_up(self) -> float:
        """Run an A = 1 and an A = 20 scene; returns the seconds it took."""
        started = time.perf_counter()
        rng = np.random.default_rng(0)
        for n_agents in (1, 20):
            window = np.cumsum(rng.normal(0, 0.1, (n_agents, self.window_steps, 2)), axis=1)
            self.predict([SceneInput(window, window[:, -1] + 5.0)])
        self.ready = True
        return time.perf_counter() - started

    def run_padded(self, batch: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        """The graph on an already padded batch: its outputs in ``OUTPUT_NAMES`` order
        (positions, velocities, forces, noise_sums, noise_ratio), compiled where one scene fits
        a bucket, else in ONNX Runtime."""
        bucket = self.compiled.bucket_for(batch) if self.compiled.available else None
        if bucket is not None:
            self.path_calls["compiled"] += 1
            return self.compiled.run(bucket, batch)
        self.path_calls["onnxruntime"] += 1
        return tuple(self.session.run(list(OUTPUT_NAMES), batch))

    def _map_calls(self, run: Callable[[list[int]], Any], chunks: list[list[int]],
                   parallel: bool = True) -> list[Any]:
        """``run`` on every chunk, ``parallel_calls`` at a time when there are several (unless
        not ``parallel``: then one after the other on the calling thread)."""
        if parallel and self._pool is not None and len(chunks) > 1:
            return list(self._pool.map(run, chunks))
        return [run(chunk) for chunk in chunks]

    def run_many_padded(self, inputs: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        """The graph on many scenes already padded to one agent count (an evaluation's
        windows: univ's 946 scenes hold 20 to 75 agents in 75 slots), as :meth:`predict` runs
        them: scenes of similar size share a call that holds only their real agents (the
        pairwise work grows with the padded count), the calls ``parallel_calls`` at a time.

        Returns:
            The outputs in ``OUTPUT_NAMES`` order in the inputs' own (S, A) layout; padding
            rows are zero.
        """
        agent_mask = inputs["agent_mask"]
        n_scenes, n_slots = agent_mask.shape
        chunks = chunk_scenes(agent_mask.sum(axis=1).tolist(), self.parallel_calls,
                              self.max_batch_agents)
        per_agent = {name for name, (shape, _, _) in INPUTS.items() if shape.startswith("S, A")}

        def run(chunk: list[int]) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
            scenes = np.asarray(chunk)
            n_real = max(1, int(agent_mask[scenes].sum(axis=1).max()))
            # Each scene's real agents first, in their order: a stable sort of "is padding".
            slots = np.argsort(~agent_mask[scenes], axis=1, kind="stable")[:, :n_real]
            batch = {name: (value if name == "module_mask" else
                            value[scenes[:, None], slots] if name in per_agent else value[scenes])
                     for name, value in inputs.items()}
            return scenes, slots, self.run_padded(batch)

        outputs = self._map_calls(run, chunks)
        results = tuple(np.zeros(fixed_shape(shape, {"S": n_scenes, "A": n_slots}), np.float64)
                        for shape, _, _ in OUTPUTS.values())
        for scenes, slots, parts in outputs:
            real = agent_mask[scenes[:, None], slots]
            rows = np.broadcast_to(scenes[:, None], slots.shape)
            for full, part, name in zip(results, parts, OUTPUT_NAMES, strict=True):
                if name in _PER_AGENT_OUTPUTS:
                    full[rows[real], slots[real]] = part[real]
                else:  # one value per scene
                    full[scenes] = part
        return results

    def predict(self, scenes: Sequence[SceneInput], module_mask: Sequence[float] = ALL_MODULES_ON,
                parallel: bool = True) -> list[ScenePrediction]:
        """Predict every scene; scenes of similar size share a padded call, and the calls of a
        large batch run ``parallel_calls`` at a time (``parallel`` False: all on the calling
        thread, for a caller that runs several predicts at once itself)."""
        if not scenes:
            return []
        for i, scene in enumerate(scenes):  # errors name the caller's index, not a chunk's
            _check_scene(i, scene, self.window_steps)
        if parallel and self._pool is not None and len(scenes) > 1 and all(
                self.compiled.holds(*_scene_size(s)) for s in scenes):
            # Scenes that each fit a bucket (a planner's variants: candidate plans, modes; a
            # batch of small scenes) run compiled one a call, parallel_calls at a time, each
            # call in a context of its own: faster here than padding them into ONNX Runtime
            # calls from 3 scenes to 50 (docs/benchmarks.md).
            chunks = [[i] for i in range(len(scenes))]
        else:
            chunks = chunk_scenes([scene.n_agents for scene in scenes],
                                  self.parallel_calls if parallel else 1, self.max_batch_agents)

        def run(chunk: list[int]) -> tuple[np.ndarray, ...]:
            batch = _padded([scenes[i] for i in chunk], module_mask)
            outputs = self.run_padded(batch)
            return (*outputs, self._chunk_covariance(batch["window"], outputs[0],
                                                     [scenes[i].mode_copy for i in chunk]))

        outputs = self._map_calls(run, chunks, parallel)
        results: list[ScenePrediction | None] = [None] * len(scenes)
        for chunk, (positions, velocities, forces, noise_sums, noise_ratio, covariance) in zip(
                chunks, outputs, strict=True):
            for j, i in enumerate(chunk):
                k = scenes[i].n_agents
                results[i] = ScenePrediction(positions[j, :k], velocities[j, :k], forces[j, :k],
                                             None if covariance is None else covariance[j, :k],
                                             noise_sums[j], float(noise_ratio[j]))
        return results  # type: ignore[return-value]

    def _chunk_covariance(self, window: np.ndarray, positions: np.ndarray,
                          mode_copy: Sequence[bool]) -> np.ndarray | None:
        """(S, A, 12, 3) covariances of one padded call's positions, in one call of
        sfmgnet.uncertainty (a mode copy's scaled by the card's mode_variance_scale); None
        where the card has no spread."""
        if self.spread is None:
            return None
        scale = np.where(np.asarray(mode_copy), self.spread.mode_variance_scale, 1.0)
        return position_covariance(self.spread, window, positions, scale[:, None, None])

    def describe(self) -> dict[str, Any]:
        """The model card with what this process loaded."""
        compiled = ([b.agents for b in self.compiled.buckets] if self.compiled.available
                    else self.compiled.reason)
        return {**self.card.to_json(),
                "loaded": {"path": str(self.model_path), "sha256": self.sha256,
                           "threads": self.threads, "parallel_calls": self.parallel_calls,
                           "ready": self.ready, "compiled": compiled,
                           "calls_by_path": dict(self.path_calls),
                           "horizon_steps": HORIZON_STEPS, "forces": list(PREDICTED_FORCES)}}
