"""Trajnet++ scenes as protocol windows, and our windows and predictions as Trajnet++ files.

A Trajnet++ scene is one window whose target is its primary pedestrian: its last 20 frames
(Trajnet++ gives 9 observed and 12 predicted at 0.4 s; our protocol observes 8, so the first
observed frame is not used) with the primary annotated throughout. Its other pedestrians are
in the scene if annotated at the last two observed frames, as in our windows. Trajnet++ files
hold no obstacles, groups or destinations.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from sfmgnet.contract import ANNOTATION_STEP_S, NO_GROUP
from sfmgnet.data.trajnet import TrajnetPrediction, TrajnetScene, read_trajnet
from sfmgnet.evaluate.windows import (
    HORIZON_STEPS,
    MIN_HISTORY_STEPS,
    OBSERVED_STEPS,
    PROTOCOL_STEPS,
    WindowBatch,
)

logger = logging.getLogger(__name__)


def trajnet_windows(scenes: list[TrajnetScene], name: str) -> tuple[WindowBatch, list[int]]:
    """The windows of ``scenes`` (one per usable scene), and the index of each window's
    scene in ``scenes``; a scene shorter than 20 frames, not 0.4 s apart, or whose primary
    misses one of them is left out (logged with the count)."""
    usable, skipped = [], 0
    for index, scene in enumerate(scenes):
        frames = scene.frames[-PROTOCOL_STEPS:]
        steps = np.diff(frames)
        if (len(frames) < PROTOCOL_STEPS or (len(steps) and (steps != steps[0]).any())
                or not scene.known[0, -PROTOCOL_STEPS:].all()
                or abs(1.0 / scene.fps - ANNOTATION_STEP_S) > 1e-6):
            skipped += 1
            continue
        usable.append(index)
    if skipped:
        logger.warning("%s: %d of %d scenes left out (fewer than %d frames at 0.4 s with the "
                       "primary throughout)", name, skipped, len(scenes), PROTOCOL_STEPS)
    n = len(usable)
    seen_last = [scenes[i].known[:, -HORIZON_STEPS - MIN_HISTORY_STEPS:-HORIZON_STEPS].all(1)
                 for i in usable]
    n_agents = max((int(s.sum()) for s in seen_last), default=1)
    position = np.zeros((n, n_agents, PROTOCOL_STEPS, 2))
    known = np.zeros((n, n_agents, PROTOCOL_STEPS), bool)
    agent_id = np.full((n, n_agents), -1, np.int64)
    for w, (i, keep) in enumerate(zip(usable, seen_last, strict=True)):
        rows = np.flatnonzero(keep)  # the primary (row 0) first
        position[w, :len(rows)] = scenes[i].positions[rows, -PROTOCOL_STEPS:]
        known[w, :len(rows)] = scenes[i].known[rows, -PROTOCOL_STEPS:]
        agent_id[w, :len(rows)] = scenes[i].ids[rows]
    agent_mask = agent_id >= 0
    position = np.where(known[..., None], position, 0.0)
    empty = np.zeros((n, 0))
    return WindowBatch(
        scene=name, recording=np.full(n, name),
        start_frame=np.array([scenes[i].frames[-PROTOCOL_STEPS] for i in usable], np.int64),
        agent_id=agent_id, agent_mask=agent_mask,
        history=position[:, :, :OBSERVED_STEPS], history_mask=known[:, :, :OBSERVED_STEPS],
        future=position[:, :, OBSERVED_STEPS:], future_mask=known[:, :, OBSERVED_STEPS:],
        target_mask=agent_mask & (np.arange(n_agents) == 0)[None],
        group_id=np.full((n, n_agents), NO_GROUP, np.int64),
        segments=np.zeros((n, 0, 2, 2)), segment_mask=empty.astype(bool),
        circles=np.zeros((n, 0, 3)), circle_mask=empty.astype(bool),
        destinations=np.zeros((n, 0, 2)), destination_mask=empty.astype(bool),
        step_s=ANNOTATION_STEP_S,
    ), usable


def trajnet_folder_windows(root: Path) -> dict[str, WindowBatch]:
    """Every ``.ndjson`` file under ``root`` as a scene named by its path (without suffix)."""
    files = sorted(root.rglob("*.ndjson"))
    return {str(path.relative_to(root).with_suffix("")):
            trajnet_windows(read_trajnet(path), path.stem)[0] for path in files}


def windows_as_trajnet(windows: WindowBatch) -> list[TrajnetScene]:
    """Each target of ``windows`` as a Trajnet++ scene (the target primary, every other agent
    of its window beside it): what a Trajnet++ test file of our data looks like. Each scene
    gets frames of its own (scene k: 20k … 20k + 19), so that windows of one recording that
    overlap in time cannot mix."""
    out = []
    for s, a in zip(*np.nonzero(windows.target_mask), strict=True):
        rows = [a, *[k for k in np.flatnonzero(windows.agent_mask[s]) if k != a]]
        positions = np.concatenate([windows.history[s, rows], windows.future[s, rows]], axis=1)
        known = np.concatenate([windows.history_mask[s, rows], windows.future_mask[s, rows]],
                               axis=1)
        frames = len(out) * PROTOCOL_STEPS + np.arange(PROTOCOL_STEPS)
        out.append(TrajnetScene(len(out), int(windows.agent_id[s, a]), frames,
                                windows.agent_id[s, rows], positions, known,
                                1.0 / ANNOTATION_STEP_S))
    return out


def predictions_as_trajnet(windows: WindowBatch, usable: list[int], scenes: list[TrajnetScene],
                           positions: np.ndarray) -> list[TrajnetPrediction]:
    """A predictor's positions (S, A, 12, 2) of :func:`trajnet_windows`'s windows, as the
    predictions of their Trajnet++ scenes (every agent of each window, the primary first)."""
    out = []
    for w, index in enumerate(usable):
        rows = np.flatnonzero(windows.agent_mask[w])
        out.append(TrajnetPrediction(scenes[index], windows.agent_id[w, rows], positions[w, rows],
                                     scenes[index].frames[-HORIZON_STEPS:]))
    return out
