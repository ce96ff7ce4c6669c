"""Predictions of many windows on a Ray cluster (Ray Data), gathered in the single process's
order: what ``sfmgnet evaluate --ray`` and ``sfmgnet score --ray`` run.

The windows of every scene are cut into blocks of consecutive start frames (one Ray Data
block each, a pickled :class:`WindowBatch` slice); an actor pool maps them, each actor
building the predictors once (the ONNX engine loaded once per actor, one graph call at a
time on the one CPU it holds); the driver puts each scene's blocks back in order. A
predictor's numbers do not depend on which entries share its call, so the gathered
predictions are the single process's (``tests/evaluate/test_ray_predictions.py``).

Ray is the ``[scale]`` extra: this module imports it only when called.
"""

from __future__ import annotations

import logging
import pickle
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sfmgnet.evaluate.predictors import Prediction, Predictor
from sfmgnet.evaluate.windows import HORIZON_STEPS, WindowBatch

logger = logging.getLogger(__name__)

#: Start frames per block: univ's 946 become 30 blocks, enough to keep a few actors busy and
#: few enough that each call is long against Ray's per-block cost.
DEFAULT_BLOCK_ENTRIES = 32
#: What to install where Ray is missing.
RAY_INSTALL_HINT = "pip install 'sfmgnet[scale]' (Ray Data is an extra, not needed to serve)"


class RayUnavailableError(RuntimeError):
    """Ray is not installed, or the cluster at the given address cannot be reached."""


@dataclass(frozen=True)
class PredictorSpec:
    """What an actor needs to build the predictors itself (``registry.build_predictors``'
    arguments; paths absolute, as every node must find them at the same place)."""

    names: tuple[str, ...]
    goal_source: str | None = None
    model: Path = Path("models/sfmgnet.pt")
    synthetic_model: Path = Path("models/sfmgnet-synthetic.pt")
    onnx_model: Path = Path("models/sfmgnet.onnx")

    def absolute(self) -> PredictorSpec:
        return PredictorSpec(self.names, self.goal_source, self.model.resolve(),
                             self.synthetic_model.resolve(), self.onnx_model.resolve())

    def build(self) -> list[Predictor]:
        from sfmgnet.evaluate.registry import build_predictors

        predictors, _ = build_predictors(list(self.names), "rollout", self.goal_source,
                                         self.model, self.synthetic_model, self.onnx_model,
                                         engine_calls=1)
        return predictors


class BlockPredictor:
    """The Ray Data callable class: its predictors built once per actor, then each batch of
    pickled window blocks predicted by every one of them."""

    def __init__(self, spec: PredictorSpec) -> None:
        self.predictors = spec.build()

    def __call__(self, batch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        answers = []
        for blob in batch["windows"]:
            windows: WindowBatch = pickle.loads(blob)
            answers.append(pickle.dumps(
                {p.name: _arrays_of(p.predict(windows)) for p in self.predictors},
                protocol=pickle.HIGHEST_PROTOCOL))
        return {"block": batch["block"], "predictions": np.array(answers, dtype=object)}


def _arrays_of(prediction: Prediction) -> tuple[np.ndarray, np.ndarray | None]:
    """What comes back of a prediction: positions and covariances (the harness reads no
    forces; they would be 2.5 times the positions' bytes)."""
    return prediction.positions, prediction.covariance


@dataclass(frozen=True)
class Block:
    """Entries ``start``:``stop`` of scene ``scene``."""

    scene: str
    start: int
    stop: int


def cut_into_blocks(scenes: Mapping[str, WindowBatch], entries_per_block: int
                    ) -> list[Block]:
    """Every scene's entries in blocks of at most ``entries_per_block`` consecutive ones."""
    return [Block(name, start, min(start + entries_per_block, windows.n_scenes))
            for name, windows in scenes.items()
            for start in range(0, windows.n_scenes, entries_per_block)]


@dataclass
class RayScoring:
    """A connection to a Ray cluster that predicts scenes of windows with an actor pool.

    Attributes:
        address: ``"local"`` (start a Ray on this machine with ``workers`` CPUs) or a
            cluster's address (``ray://host:10001``, ``host:6379``, ``auto``).
        workers: actors in the pool, one CPU each (None: every CPU the cluster has).
        entries_per_block: start frames per Ray Data block.
    """

    address: str = "local"
    workers: int | None = None
    entries_per_block: int = DEFAULT_BLOCK_ENTRIES
    #: Seconds from the start of the last :meth:`predict` to each block's arrival, in order
    #: of arrival (the steady rate is the blocks after the first over the time after it).
    arrivals_s: list[float] = field(default_factory=list)

    def connect(self) -> int:
        """Join (or start) the cluster; returns the actor pool's size."""
        try:
            import ray
            import ray.data
        except ImportError as error:
            raise RayUnavailableError(f"--ray needs Ray: {RAY_INSTALL_HINT}") from error
        if not ray.is_initialized():
            try:
                if self.address == "local":
                    ray.init(num_cpus=self.workers, include_dashboard=False,
                             log_to_driver=False, logging_level=logging.WARNING)
                else:
                    ray.init(address=self.address, log_to_driver=False,
                             logging_level=logging.WARNING)
            except (ConnectionError, RuntimeError, ValueError) as error:
                raise RayUnavailableError(f"--ray {self.address}: {error}") from error
        context = ray.data.DataContext.get_current()
        context.enable_progress_bars = False
        context.execution_options.preserve_order = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        return max(1, min(self.workers or cpus, cpus))

    def predict(self, scenes: Mapping[str, WindowBatch], spec: PredictorSpec
                ) -> dict[str, dict[str, Prediction]]:
        """Every predictor of ``spec`` on every scene: scene → predictor name → Prediction,
        the entries in each scene's own order."""
        import ray.data

        started = time.perf_counter()
        self.arrivals_s = []
        pool = self.connect()
        blocks = cut_into_blocks(scenes, self.entries_per_block)
        rows = [{"block": k, "windows": pickle.dumps(
            scenes[b.scene].select(np.arange(b.start, b.stop)), protocol=pickle.HIGHEST_PROTOCOL)}
            for k, b in enumerate(blocks)]
        if not rows:  # nothing to predict: every scene is empty
            return {name: dict(_gathered(name, spec.names, windows, [], {}))
                    for name, windows in scenes.items()}
        pool = min(pool, len(rows))  # no actor without a block to predict
        dataset = ray.data.from_items(rows, override_num_blocks=len(rows))
        mapped = dataset.map_batches(
            BlockPredictor, fn_constructor_kwargs={"spec": spec.absolute()},
            batch_size=1, batch_format="numpy", num_cpus=1,
            compute=ray.data.ActorPoolStrategy(size=pool))
        found: dict[int, dict[str, tuple[np.ndarray, np.ndarray | None]]] = {}
        for batch in mapped.iter_batches(batch_format="numpy", batch_size=None):
            for k, blob in zip(batch["block"].tolist(), batch["predictions"], strict=True):
                found[int(k)] = pickle.loads(blob)
                self.arrivals_s.append(time.perf_counter() - started)
        missing = sorted(set(range(len(blocks))) - set(found))
        if missing:
            raise RuntimeError(f"Ray returned no predictions for blocks {missing[:5]}")
        return {name: dict(_gathered(name, spec.names, windows, blocks, found))
                for name, windows in scenes.items()}


def _gathered(scene: str, names: Sequence[str], windows: WindowBatch, blocks: list[Block],
              found: Mapping[int, Mapping[str, tuple[np.ndarray, np.ndarray | None]]]
              ) -> Iterator[tuple[str, Prediction]]:
    """Each predictor's prediction of ``scene`` (its ``windows``), its blocks joined in entry
    order; a scene without entries gets empty positions."""
    mine = sorted((b.start, k) for k, b in enumerate(blocks) if b.scene == scene)
    for name in names:
        parts = [found[k][name] for _, k in mine]
        if not parts:
            yield name, Prediction(np.zeros((0, windows.agent_mask.shape[1], HORIZON_STEPS, 2)))
            continue
        covariance = (None if any(c is None for _, c in parts)
                      else np.concatenate([c for _, c in parts]))
        yield name, Prediction(np.concatenate([p for p, _ in parts]), covariance=covariance)


@dataclass(frozen=True)
class GatheredPredictor:
    """A predictor whose predictions were made elsewhere (on Ray): the harness scores them
    with the same code as a local predictor's. It answers for the very window batches it was
    made for (by identity: a scene's name in the caller's mapping need not be its
    ``WindowBatch.scene``, e.g. the synthetic crowd's noisy copy)."""

    name: str
    scenes: Mapping[str, WindowBatch]
    by_scene: Mapping[str, Prediction]

    def predict(self, windows: WindowBatch) -> Prediction:
        name = next((n for n, w in self.scenes.items() if w is windows), None)
        if name is None:
            raise ValueError(f"{self.name}: no prediction was gathered for these windows "
                             f"({windows.scene}, {windows.n_scenes} entries)")
        return self.by_scene[name]


def gathered_predictors(scenes: Mapping[str, WindowBatch], spec: PredictorSpec,
                        scoring: RayScoring) -> list[Predictor]:
    """``spec``'s predictors, each answering from what ``scoring`` predicted on Ray."""
    predicted = scoring.predict(scenes, spec)
    return [GatheredPredictor(name, scenes, {scene: predicted[scene][name] for scene in scenes})
            for name in spec.names]


def describe_cluster() -> dict[str, Any]:
    """The connected cluster's nodes and CPUs (for the printed report)."""
    import ray

    return {"nodes": len([n for n in ray.nodes() if n.get("Alive")]),
            "cpus": int(ray.cluster_resources().get("CPU", 0))}
