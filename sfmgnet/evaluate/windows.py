"""The evaluation protocol: 8 observed and 12 predicted annotation steps of 0.4 s.

A *window* is a (target pedestrian, start frame) pair at which the target is annotated in all
20 consecutive steps. Windows with the same start frame share one scene: every pedestrian
annotated at the last two observed steps (so it has a velocity), with the history it has. A
:class:`WindowBatch` holds one entry per distinct start frame, padded over agents, with a
target mask, so a predictor sees each scene once and a whole recording is one call.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from sfmgnet.contract import HORIZON_STEPS, NO_GROUP, OBSERVED_STEPS
from sfmgnet.data.base import Recording, Scene

#: Annotation steps of one protocol window: observed, then predicted (8 + 12 = 20, 8 s).
PROTOCOL_STEPS = OBSERVED_STEPS + HORIZON_STEPS
#: A non-target pedestrian joins a scene when annotated at the last this many observed steps.
MIN_HISTORY_STEPS = 2


@dataclass(frozen=True)
class WindowBatch:
    """Scenes at distinct start frames (S of them), padded to A agents, M segments, C circles
    and D destinations. Step axes: ``history`` covers observed steps 0..7 (7 = the last
    observed, "now"), ``future`` steps 8..19, both at ``step_s``.

    Attributes:
        scene: scene name; recording: (S,) recording name of each entry.
        start_frame: (S,) int64 frame number of observed step 0.
        agent_id: (S, A) int64; agent_mask: (S, A) bool.
        history: (S, A, 8, 2) float64 [m]; history_mask: (S, A, 8) bool.
        future: (S, A, 12, 2) float64 [m]; future_mask: (S, A, 12) bool.
        target_mask: (S, A) bool: annotated in all 20 steps (these carry the metrics).
        group_id: (S, A) int64, −1 for none.
        segments: (S, M, 2, 2) [m]; segment_mask: (S, M) bool.
        circles: (S, C, 3) [m]; circle_mask: (S, C) bool.
        destinations: (S, D, 2) [m]; destination_mask: (S, D) bool.
        step_s: annotation step [s].
    """

    scene: str
    recording: np.ndarray
    start_frame: np.ndarray
    agent_id: np.ndarray
    agent_mask: np.ndarray
    history: np.ndarray
    history_mask: np.ndarray
    future: np.ndarray
    future_mask: np.ndarray
    target_mask: np.ndarray
    group_id: np.ndarray
    segments: np.ndarray
    segment_mask: np.ndarray
    circles: np.ndarray
    circle_mask: np.ndarray
    destinations: np.ndarray
    destination_mask: np.ndarray
    step_s: float

    @property
    def n_scenes(self) -> int:
        return len(self.start_frame)

    @property
    def n_windows(self) -> int:
        """Number of protocol windows: (target, start frame) pairs."""
        return int(self.target_mask.sum())

    def select(self, index: np.ndarray) -> WindowBatch:
        """The entries ``index`` (an index array or boolean mask over S)."""
        values = {}
        for f in fields(self):
            value = getattr(self, f.name)
            values[f.name] = value[index] if isinstance(value, np.ndarray) else value
        return WindowBatch(**values)


def _pad_axis(array: np.ndarray, axis: int, size: int, fill: float | int | bool) -> np.ndarray:
    missing = size - array.shape[axis]
    if missing <= 0:
        return array
    shape = list(array.shape)
    shape[axis] = missing
    return np.concatenate([array, np.full(shape, fill, dtype=array.dtype)], axis=axis)


def _broadcast_context(items: np.ndarray, n_scenes: int) -> tuple[np.ndarray, np.ndarray]:
    stacked = np.broadcast_to(items, (n_scenes, *items.shape)).copy()
    return stacked, np.ones(stacked.shape[:2], bool)


def build_windows(recording: Recording, scene: str = "", with_future: bool = True
                  ) -> WindowBatch:
    """Every protocol window of one recording, grouped by start frame.

    ``with_future`` False: the observation windows of a recording to predict, not score
    (``sfmgnet score``): at every annotated frame as "now" (the first 2.8 s of a recording
    included, where the start frame precedes the file's first), everyone annotated there and
    one step before is a target, the future is empty (its mask all False).
    """
    steps_wanted = PROTOCOL_STEPS if with_future else OBSERVED_STEPS
    # Each frame of the file is a window's first step, or (observation windows) its last.
    first_step = 0 if with_future else 1 - OBSERVED_STEPS
    tracks = recording.tracks
    frames = np.unique(tracks.frame)
    ids = np.unique(tracks.agent_id)
    frame_index = np.searchsorted(frames, tracks.frame)
    id_index = np.searchsorted(ids, tracks.agent_id)
    present = np.zeros((len(frames), len(ids)), bool)
    position = np.zeros((len(frames), len(ids), 2))
    present[frame_index, id_index] = True
    position[frame_index, id_index] = tracks.position

    # step_index[i, k]: index of frame frames[i] + k·stride, or −1 if no annotation has it.
    wanted = frames[:, None] + tracks.frame_stride * (first_step
                                                      + np.arange(steps_wanted)[None, :])
    step_index = np.searchsorted(frames, wanted)
    found = step_index < len(frames)
    found[found] = frames[step_index[found]] == wanted[found]
    step_index = np.where(found, step_index, 0)
    # annotated[i, k, a]: agent a is annotated k steps after start frame i.
    annotated = present[step_index] & found[:, :, None]
    # In a window's scene: annotated at the last MIN_HISTORY_STEPS observed steps.
    joins = annotated[:, OBSERVED_STEPS - MIN_HISTORY_STEPS:OBSERVED_STEPS].all(axis=1)
    target = annotated.all(axis=1) if with_future else joins
    starts = np.flatnonzero(target.any(axis=1))
    in_scene = joins[starts]
    n_agents = int(in_scene.sum(axis=1).max()) if len(starts) else 0
    # The first n_agents agents present in each scene, in id order (stable sort keeps it).
    columns = np.argsort(~in_scene, axis=1, kind="stable")[:, :n_agents]
    rows = starts[:, None]
    agent_mask = np.take_along_axis(in_scene, columns, axis=1)
    steps = step_index[starts]  # (S, 20)
    pos = position[steps[:, None, :], columns[:, :, None]]  # (S, A, 20, 2)
    seen = annotated[starts[:, None, None], np.arange(steps_wanted)[None, None, :],
                     columns[:, :, None]] & agent_mask[:, :, None]  # (S, A, 20)
    pos = np.where(seen[..., None], pos, 0.0)
    if not with_future:  # an empty future: the protocol's shapes, nothing known
        pos = _pad_axis(pos, 2, PROTOCOL_STEPS, 0.0)
        seen = _pad_axis(seen, 2, PROTOCOL_STEPS, False)

    group_of = np.full(len(ids), NO_GROUP, np.int64)
    for k, members in enumerate(recording.groups):
        group_of[np.searchsorted(ids, members)] = k
    group_id = np.where(agent_mask, group_of[columns], NO_GROUP)

    n_scenes = len(starts)
    segments, segment_mask = _broadcast_context(recording.segments, n_scenes)
    circles, circle_mask = _broadcast_context(recording.circles, n_scenes)
    destinations, destination_mask = _broadcast_context(recording.destinations, n_scenes)
    return WindowBatch(
        scene=scene,
        recording=np.full(n_scenes, recording.name),
        start_frame=frames[starts] + first_step * tracks.frame_stride,
        agent_id=np.where(agent_mask, ids[columns], -1),
        agent_mask=agent_mask,
        history=pos[:, :, :OBSERVED_STEPS],
        history_mask=seen[:, :, :OBSERVED_STEPS],
        future=pos[:, :, OBSERVED_STEPS:],
        future_mask=seen[:, :, OBSERVED_STEPS:],
        target_mask=target[rows, columns] & agent_mask,
        group_id=group_id,
        segments=segments,
        segment_mask=segment_mask,
        circles=circles,
        circle_mask=circle_mask,
        destinations=destinations,
        destination_mask=destination_mask,
        step_s=tracks.step_s,
    )


#: Fill values for padding each field of a WindowBatch.
_PAD = {"agent_id": -1, "group_id": NO_GROUP}


def concatenate(batches: list[WindowBatch], scene: str) -> WindowBatch:
    """Join batches (e.g. the recordings of one scene) along S, padding A, M, C and D."""
    if not batches:
        raise ValueError("concatenate: no batches")
    if len({b.step_s for b in batches}) != 1:
        raise ValueError("concatenate: batches have different annotation steps")
    padded_axes = {
        "agent_id": 1, "agent_mask": 1, "history": 1, "history_mask": 1, "future": 1,
        "future_mask": 1, "target_mask": 1, "group_id": 1, "segments": 1, "segment_mask": 1,
        "circles": 1, "circle_mask": 1, "destinations": 1, "destination_mask": 1,
    }
    values: dict[str, object] = {"scene": scene, "step_s": batches[0].step_s}
    for name in ("recording", "start_frame", *padded_axes):
        arrays = [getattr(b, name) for b in batches]
        if name in padded_axes:
            axis = padded_axes[name]
            size = max(a.shape[axis] for a in arrays)
            fill = _PAD.get(name, False if arrays[0].dtype == bool else 0)
            arrays = [_pad_axis(a, axis, size, fill) for a in arrays]
        values[name] = np.concatenate(arrays, axis=0)
    return WindowBatch(**values)  # type: ignore[arg-type]


def scene_windows(scene: Scene) -> WindowBatch:
    """Every window of every recording of ``scene``, as one batch."""
    return concatenate([build_windows(r, scene.name) for r in scene.recordings], scene.name)


def observation_windows(scene: Scene) -> WindowBatch:
    """Every observation window of every recording of ``scene`` (``build_windows`` without a
    future: what ``sfmgnet score`` predicts), as one batch."""
    return concatenate([build_windows(r, scene.name, with_future=False)
                        for r in scene.recordings], scene.name)


def with_position_noise(windows: WindowBatch, std_m: float, seed: int = 0) -> WindowBatch:
    """The same windows with Gaussian noise of ``std_m`` [m] on every observed position
    (seeded); the futures stay exact."""
    noise = np.random.default_rng(seed).normal(0.0, std_m, windows.history.shape)
    noisy = np.where(windows.history_mask[..., None], windows.history + noise, 0.0)
    return replace(windows, history=noisy)
