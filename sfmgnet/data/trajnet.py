"""Trajnet++ scene files (``.ndjson``): one JSON object per line, ``{"scene": {"id", "p",
"s", "e", "fps", "tag"}}`` (a scene: its primary pedestrian ``p`` over frames ``s``..``e``)
or ``{"track": {"f", "p", "x", "y"}}`` (a position [m] of pedestrian ``p`` at frame ``f``;
prediction files add ``prediction_number`` and ``scene_id``). The reader survives what such
files hold in practice: blank lines, duplicate rows, unknown keys, a scene whose primary has
no track; a line that is not JSON or a row without its fields is an error naming the file and
line. stdlib and numpy only."""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The Trajnet++ benchmark's annotation rate [frames/s] (0.4 s between frames).
TRAJNET_FPS = 2.5


class TrajnetFormatError(ValueError):
    """A line of a Trajnet++ file that cannot be read."""


@dataclass(frozen=True)
class TrajnetScene:
    """One scene: ``frames`` (T,) its frame numbers in order; ``ids`` (P,) pedestrians, the
    primary first; ``positions`` (P, T, 2) [m] with ``known`` (P, T) where annotated."""

    scene_id: int
    primary: int
    frames: np.ndarray
    ids: np.ndarray
    positions: np.ndarray
    known: np.ndarray
    fps: float


def read_trajnet(path: Path) -> list[TrajnetScene]:
    """Every scene of a Trajnet++ file, in file order; pedestrians present in none of a
    scene's frames are not in it (as Trajnet++'s own reader does).

    Raises:
        TrajnetFormatError: a line that is not JSON, or a row missing a field.
    """
    tracks: dict[int, dict[int, tuple[float, float]]] = defaultdict(dict)  # frame → p → xy
    scenes = []
    with open(path, encoding="utf-8") as lines:
        for number, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                if "track" in row:
                    t = row["track"]
                    tracks[int(t["f"])].setdefault(int(t["p"]), (float(t["x"]), float(t["y"])))
                elif "scene" in row:
                    s = row["scene"]
                    scenes.append((int(s["id"]), int(s["p"]), int(s["s"]), int(s["e"]),
                                   float(s.get("fps") or TRAJNET_FPS)))
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
                raise TrajnetFormatError(f"{path}:{number}: {error}") from error
    out = []
    for scene_id, primary, start, end, fps in scenes:
        frames = np.array([f for f in range(start, end + 1) if f in tracks], dtype=np.int64)
        present = sorted({p for f in frames.tolist() for p in tracks[f]} - {primary})
        ids = np.array([primary, *present], dtype=np.int64)
        positions = np.zeros((len(ids), len(frames), 2))
        known = np.zeros((len(ids), len(frames)), bool)
        row_of = {int(p): i for i, p in enumerate(ids)}
        for k, frame in enumerate(frames.tolist()):
            for p, xy in tracks[frame].items():
                if p in row_of:
                    positions[row_of[p], k], known[row_of[p], k] = xy, True
        out.append(TrajnetScene(scene_id, primary, frames, ids, positions, known, fps))
    return out


def scene_row(scene: TrajnetScene, last_frame: int) -> str:
    """The ``scene`` line of ``scene``, ending at ``last_frame``."""
    return json.dumps({"scene": {"id": scene.scene_id, "p": scene.primary,
                                 "s": int(scene.frames[0]), "e": last_frame,
                                 "fps": scene.fps}}) + "\n"


def write_trajnet(path: Path, scenes: list[TrajnetScene]) -> None:
    """Scenes as a Trajnet++ file (scene rows, then their annotated track rows, full
    precision); a pedestrian in several scenes is written once per frame."""
    written: set[tuple[int, int]] = set()
    with open(path, "w", encoding="utf-8") as out:
        for scene in scenes:
            out.write(scene_row(scene, int(scene.frames[-1])))
        for scene in scenes:
            for row, pedestrian in enumerate(scene.ids.tolist()):
                for k, frame in enumerate(scene.frames.tolist()):
                    if scene.known[row, k] and (frame, pedestrian) not in written:
                        written.add((frame, pedestrian))
                        x, y = scene.positions[row, k].tolist()
                        out.write(json.dumps({"track": {"f": frame, "p": pedestrian, "x": x,
                                                        "y": y}}) + "\n")


@dataclass(frozen=True)
class TrajnetPrediction:
    """A scene's predictions: ``ids`` (P,) the pedestrians predicted (the primary first),
    ``positions`` (P, H, 2) [m] at ``frames`` (H,)."""

    scene: TrajnetScene
    ids: np.ndarray
    positions: np.ndarray
    frames: np.ndarray


def write_predictions(path: Path, predictions: list[TrajnetPrediction]) -> None:
    """Predictions in Trajnet++'s submission format: each scene's row, then a track row with
    ``prediction_number`` 0 and ``scene_id`` for every predicted pedestrian (the primary
    first) at every predicted frame, full precision (Trajnet++'s own writer rounds to 1 cm)."""
    with open(path, "w", encoding="utf-8") as out:
        for found in predictions:
            scene = found.scene
            out.write(scene_row(scene, int(found.frames[-1])))
            for pedestrian, path_xy in zip(found.ids.tolist(), found.positions.tolist(),
                                           strict=True):
                for frame, (x, y) in zip(found.frames.tolist(), path_xy, strict=True):
                    out.write(json.dumps({"track": {"f": frame, "p": pedestrian, "x": x,
                                                    "y": y, "prediction_number": 0,
                                                    "scene_id": scene.scene_id}}) + "\n")
