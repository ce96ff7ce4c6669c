"""The synthetic training crowd: generation, the run-level split, and its ``.npz`` file.

One file holds every run of a ``sfmgnet simulate`` call, padded to the largest agent count,
with the metadata needed to reproduce it (seed, every parameter, code version and hash) and a
hash of its content. The same seed and code give byte-identical files.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

import sfmgnet
from sfmgnet.config import CrowdConfig, SFMGParams
from sfmgnet.contract import FORCE_COMPONENTS, NO_GROUP, SCHEMA_VERSION
from sfmgnet.npz import content_sha256, write_npz
from sfmgnet.sim.crossing import RunAgents, crossing_walls, sample_run
from sfmgnet.sim.simulator import Scenes, simulate

logger = logging.getLogger(__name__)

FORMAT_NAME = "sfmgnet.synthetic-crowd"
SPLIT_NAMES = ("train", "dev", "test")

#: Sources whose bytes define the generated data; their hash goes into the metadata.
_CODE_FILES = (
    "config.py",
    "contract.py",
    "npz.py",
    "physics/geometry.py",
    "physics/forces.py",
    "physics/integrate.py",
    "sim/crossing.py",
    "sim/simulator.py",
    "sim/crowd.py",
)


def code_sha256() -> str:
    """SHA-256 of the source files that define the simulation."""
    root = Path(sfmgnet.__file__).parent
    digest = hashlib.sha256()
    for relative in _CODE_FILES:
        digest.update(relative.encode())
        digest.update((root / relative).read_bytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class SyntheticCrowd:
    """Every run of a synthetic crowd (R runs, T steps, A agent slots).

    Attributes:
        position: (R, T, A, 2) float32 [m]; velocity: (R, T, A, 2) float32 [m/s].
        active: (R, T, A) bool, the agent is in the scene at step t.
        forces: (R, T, A, 5, 2) float32 [m/s²] in ``contract.FORCE_COMPONENTS`` order.
        total: (R, T, A, 2) float32 [m/s²], the sum of the components.
        goal: (R, A, 2) float32 [m]; desired_speed: (R, A) float32 [m/s].
        group_id: (R, A) int64, −1 for none; agent_mask: (R, A) bool (the slot holds an agent).
        arrived_step: (R, A) int64, step at which the agent left at its goal, −1 if never.
        segments: (R, M, 2, 2) float32 [m]; segment_mask: (R, M) bool.
        circles: (R, C, 3) float32 [m]; circle_mask: (R, C) bool.
        split: (R,) int8: 0 train, 1 dev, 2 test (``SPLIT_NAMES``).
        metadata: JSON-safe dict: format, seed, parameters, code version and hash,
            ``content_sha256``.
    """

    position: np.ndarray
    velocity: np.ndarray
    active: np.ndarray
    forces: np.ndarray
    total: np.ndarray
    goal: np.ndarray
    desired_speed: np.ndarray
    group_id: np.ndarray
    agent_mask: np.ndarray
    arrived_step: np.ndarray
    segments: np.ndarray
    segment_mask: np.ndarray
    circles: np.ndarray
    circle_mask: np.ndarray
    split: np.ndarray
    metadata: dict[str, Any]

    @property
    def n_runs(self) -> int:
        return self.position.shape[0]

    @property
    def dt_s(self) -> float:
        return float(self.metadata["crowd"]["dt_s"])

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array field by name (what the file and the content hash hold)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "metadata"}

    def runs_in(self, split: str) -> np.ndarray:
        """Indices of the runs in ``split`` ("train", "dev" or "test")."""
        if split not in SPLIT_NAMES:
            raise ValueError(f"split must be one of {SPLIT_NAMES}, got {split!r}")
        return np.flatnonzero(self.split == SPLIT_NAMES.index(split))

    def force(self, component: str) -> np.ndarray:
        """(R, T, A, 2) force component by name, e.g. ``"group"``."""
        if component not in FORCE_COMPONENTS:
            raise ValueError(f"component must be one of {FORCE_COMPONENTS}, got {component!r}")
        return self.forces[..., FORCE_COMPONENTS.index(component), :]

    def save(self, path: str | Path) -> None:
        arrays = self.arrays()
        arrays["metadata"] = np.frombuffer(
            json.dumps(self.metadata, sort_keys=True).encode(), dtype=np.uint8
        )
        write_npz(path, arrays)

    @classmethod
    def load(cls, path: str | Path) -> SyntheticCrowd:
        """Read a file written by :meth:`save`; checks its format and content hash."""
        with np.load(path, allow_pickle=False) as archive:
            names = set(archive.files)
            expected = {f.name for f in fields(cls)}
            if missing := expected - names:
                raise ValueError(f"{path}: not a synthetic crowd file, missing {sorted(missing)}")
            data = {name: archive[name] for name in expected if name != "metadata"}
            metadata = json.loads(archive["metadata"].tobytes().decode())
        if metadata.get("format") != FORMAT_NAME:
            raise ValueError(f"{path}: format is {metadata.get('format')!r}, "
                             f"expected {FORMAT_NAME!r}")
        crowd = cls(**data, metadata=metadata)
        actual = content_sha256(crowd.arrays())
        if actual != metadata.get("content_sha256"):
            raise ValueError(f"{path}: content hash {actual} does not match the recorded "
                             f"{metadata.get('content_sha256')}; the file is corrupted")
        return crowd


def split_runs(n_runs: int, cfg: CrowdConfig) -> np.ndarray:
    """Deterministic train/dev/test assignment by run, (R,) int8.

    A permutation drawn from the crowd seed's own stream puts the first ``train_fraction`` of
    runs in train, the next ``dev_fraction`` in dev, the rest in test.
    """
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 1]))
    order = rng.permutation(n_runs)
    n_train = round(cfg.train_fraction * n_runs)
    n_dev = round(cfg.dev_fraction * n_runs)
    split = np.full(n_runs, 2, np.int8)
    split[order[:n_train]] = 0
    split[order[n_train:n_train + n_dev]] = 1
    return split


def draw_runs(cfg: CrowdConfig) -> list[RunAgents]:
    """Initial conditions of every run; run r draws from child r of the seed's SeedSequence."""
    walls = crossing_walls(cfg.crossing)
    children = np.random.SeedSequence([cfg.seed, 0]).spawn(cfg.n_sims)
    return [sample_run(np.random.default_rng(child), cfg, walls) for child in children]


def scenes_from_runs(runs: list[RunAgents], cfg: CrowdConfig) -> Scenes:
    """Pad the runs into one batch; every run shares the crossing's walls and has no circles."""
    walls = crossing_walls(cfg.crossing)
    n_scenes, n_agents = len(runs), cfg.max_agents
    start = np.zeros((n_scenes, n_agents, 2))
    goal = np.zeros_like(start)
    speed = np.zeros((n_scenes, n_agents))
    mask = np.zeros((n_scenes, n_agents), bool)
    group = np.full((n_scenes, n_agents), NO_GROUP, np.int64)
    for s, run in enumerate(runs):
        n = len(run.start)
        start[s, :n], goal[s, :n] = run.start, run.goal
        speed[s, :n], mask[s, :n], group[s, :n] = run.desired_speed, True, run.group_id
    to_goal = goal - start
    heading = to_goal / np.maximum(np.linalg.norm(to_goal, axis=-1, keepdims=True), 1e-9)
    return Scenes(
        start=start,
        start_velocity=cfg.initial_speed_fraction * speed[..., None] * heading,
        goal=goal,
        desired_speed=speed,
        agent_mask=mask,
        group_id=group,
        segments=np.broadcast_to(walls, (n_scenes, *walls.shape)).copy(),
        segment_mask=np.ones((n_scenes, len(walls)), bool),
        circles=np.zeros((n_scenes, 0, 3)),
        circle_mask=np.zeros((n_scenes, 0), bool),
    )


def generate_crowd(
    cfg: CrowdConfig,
    params: SFMGParams,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
) -> SyntheticCrowd:
    """Draw and simulate every run of ``cfg`` and package the result with its metadata.

    Args:
        progress: wraps ``range(n_steps)``, e.g. ``tqdm``; None for silence.
    """
    runs = draw_runs(cfg)
    scenes = scenes_from_runs(runs, cfg)
    steps: Iterable[int] = range(cfg.n_steps)
    recording = simulate(
        scenes,
        params,
        n_steps=cfg.n_steps,
        dt_s=cfg.dt_s,
        goal_radius_m=cfg.goal_radius_m,
        noise_seed=cfg.seed,
        progress=progress(steps) if progress else steps,
    )
    f32 = np.float32
    arrays = {
        "position": recording.position,
        "velocity": recording.velocity,
        "active": recording.active,
        "forces": recording.forces,
        "total": recording.total,
        "goal": scenes.goal.astype(f32),
        "desired_speed": scenes.desired_speed.astype(f32),
        "group_id": scenes.group_id,
        "agent_mask": scenes.agent_mask,
        "arrived_step": recording.arrived_step,
        "segments": scenes.segments.astype(f32),
        "segment_mask": scenes.segment_mask,
        "circles": scenes.circles.astype(f32),
        "circle_mask": scenes.circle_mask,
        "split": split_runs(cfg.n_sims, cfg),
    }
    metadata = {
        "format": FORMAT_NAME,
        "schema_version": SCHEMA_VERSION,
        "code_version": sfmgnet.__version__,
        "code_sha256": code_sha256(),
        "seed": cfg.seed,
        "crowd": cfg.to_dict(),
        "sfmg": params.to_dict(),
        "integrator": "semi-implicit-euler",
        "force_components": list(FORCE_COMPONENTS),
        "splits": list(SPLIT_NAMES),
        "environment": "crossing-passageways",
        "content_sha256": content_sha256(arrays),
    }
    crowd = SyntheticCrowd(**arrays, metadata=metadata)
    logger.info("simulated %d runs x %d steps", cfg.n_sims, cfg.n_steps)
    return crowd
