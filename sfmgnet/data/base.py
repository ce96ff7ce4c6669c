"""What every real-data reader produces: recordings of annotated tracks with their context.

One small set of types for all dataset families (one module per family, e.g. ``opentraj``), so
the evaluation harness never knows which files a scene came from.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Environment variable naming the data root when ``--data-root`` is not given.
DATA_ROOT_ENV = "SFMGNET_DATA"


class SceneUnavailableError(LookupError):
    """The scene's files are not under the data root (or the scene name is unknown)."""


@dataclass(frozen=True)
class Tracks:
    """Annotated positions of one recording, one row per (frame, agent).

    Attributes:
        frame: (N,) int64 frame numbers as in the file.
        agent_id: (N,) int64 pedestrian ids as in the file.
        position: (N, 2) float64 ground-plane positions [m].
        frame_stride: frames per annotation step (e.g. 6 in ETH seq_eth, 10 in UCY).
        step_s: duration of one annotation step [s].
    """

    frame: np.ndarray
    agent_id: np.ndarray
    position: np.ndarray
    frame_stride: int
    step_s: float

    def __len__(self) -> int:
        return len(self.frame)


@dataclass(frozen=True)
class Recording:
    """One recording of a scene with everything a predictor may use besides the tracks.

    Attributes:
        name: recording name (e.g. ``"students03"``).
        tracks: the annotations.
        groups: tuples of agent ids walking together (each id in at most one group, every id
            present in ``tracks``, at least two members).
        segments: (M, 2, 2) obstacle line segments in the tracks' frame [m].
        circles: (C, 3) obstacle circles ``(x, y, radius)`` [m].
        destinations: (D, 2) exits assumed by the dataset's authors [m].
        homography: (3, 3) image pixels → world metres, or None.
        reference_image: path of the background image ``homography`` refers to, or None.
        notes: what the reader changed or dropped, for reports.
    """

    name: str
    tracks: Tracks
    groups: tuple[tuple[int, ...], ...] = ()
    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    destinations: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    homography: np.ndarray | None = None
    reference_image: Path | None = None
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Scene:
    """A named evaluation scene: one or more recordings (``univ`` has two)."""

    name: str
    recordings: tuple[Recording, ...]

    def recording(self, name: str | None = None) -> Recording:
        """The recording called ``name``, or the first when None."""
        if name is None:
            return self.recordings[0]
        for recording in self.recordings:
            if recording.name == name:
                return recording
        names = [r.name for r in self.recordings]
        raise KeyError(f"scene {self.name!r} has no recording {name!r}; it has {names}")


def resolve_data_root(data_root: str | os.PathLike[str] | None) -> Path:
    """``data_root`` if given, else ``$SFMGNET_DATA``; raises naming both when neither is set
    or the folder does not exist."""
    chosen = data_root if data_root is not None else os.environ.get(DATA_ROOT_ENV)
    if not chosen:
        raise FileNotFoundError(f"data_root: none given and {DATA_ROOT_ENV} is not set")
    root = Path(chosen)
    if not root.is_dir():
        source = "data_root" if data_root is not None else DATA_ROOT_ENV
        raise FileNotFoundError(f"{source}: data root {root} is not a directory")
    return root
