"""Replay a real recording into a service session, frame by frame, the way a robot would
stream what it perceives, and score the session's predictions against the ground truth."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clients.http_client import SFMGNetClient
from sfmgnet.contract import HORIZON_STEPS
from sfmgnet.data.base import Recording
from sfmgnet.evaluate.metrics import displacement_errors

#: A prediction is scored like a protocol window: the agent was seen at this many frames
#: (3.2 s) and the truth covers the whole horizon.
OBSERVED_FRAMES = 8


@dataclass(frozen=True)
class Frame:
    frame: int
    timestamp_s: float
    snapshot: dict[str, Any]


def present_groups(recording: Recording, present: set[str]) -> list[list[str]]:
    """The recording's groups as they are among the ``present`` ids: each cut to its present
    members, kept if two or more are."""
    groups = [[str(m) for m in group if str(m) in present] for group in recording.groups]
    return [group for group in groups if len(group) > 1]


def recording_frames(recording: Recording, first: int | None = None, last: int | None = None,
                     frame_id: str = "world") -> list[Frame]:
    """One snapshot per annotated frame in [first, last]; obstacles ride on the first one
    (the session keeps them), groups on every one."""
    tracks = recording.tracks
    frame_s = tracks.step_s / tracks.frame_stride
    frames = np.unique(tracks.frame)
    if first is not None:
        frames = frames[frames >= first]
    if last is not None:
        frames = frames[frames <= last]
    out = []
    for n, frame in enumerate(frames.tolist()):
        rows = np.flatnonzero(tracks.frame == frame)
        present = {str(int(tracks.agent_id[r])) for r in rows}
        snapshot: dict[str, Any] = {
            "timestamp": round(frame * frame_s, 6),
            "agents": [{"id": str(int(tracks.agent_id[r])),
                        "position": tracks.position[r].tolist()} for r in rows],
            "groups": present_groups(recording, present),
            "frame_id": frame_id,
        }
        if n == 0 and (len(recording.segments) or len(recording.circles)):
            snapshot["obstacles"] = {
                "segments": recording.segments.tolist(),
                "circles": [{"center": c[:2].tolist(), "radius": float(c[2])}
                            for c in recording.circles if c[2] > 0]}
        out.append(Frame(int(frame), snapshot["timestamp"], snapshot))
    return out


class Pacer:
    """When each message of a recording is due: at ``speed`` × its own clock from the first
    one (``speed`` 0: each as soon as the one before is answered).

    Times are ``time.perf_counter()`` seconds; a recording's times are seconds of its clock.
    """

    def __init__(self, speed: float) -> None:
        if speed < 0:
            raise ValueError(f"speed: must be >= 0, got {speed}")
        self.speed = speed
        self._origin: tuple[float, float] | None = None  # (perf_counter, recording) [s]

    def wait(self, recording_s: float) -> float:
        """Sleep until the message at ``recording_s`` is due; its due time."""
        now = time.perf_counter()
        if self._origin is None:
            self._origin = (now, recording_s)
        if self.speed == 0:
            return now
        due = self._origin[0] + (recording_s - self._origin[1]) / self.speed
        if due > now:
            time.sleep(due - now)
        return due


@dataclass
class ReplayResult:
    """Every prediction the session returned, and the scored ones' errors [m]."""

    predictions: dict[tuple[str, int], np.ndarray] = field(default_factory=dict)
    ade: list[float] = field(default_factory=list)
    fde: list[float] = field(default_factory=list)
    seconds: float = 0.0

    def summary(self) -> dict[str, Any]:
        return {"scored": len(self.ade), "predictions": len(self.predictions),
                "ade": float(np.mean(self.ade)) if self.ade else None,
                "fde": float(np.mean(self.fde)) if self.fde else None,
                "seconds": self.seconds}


def replay(client: SFMGNetClient, frames: Sequence[Frame], session_id: str,
           speed: float = 1.0) -> ReplayResult:
    """Send every frame to ``session_id`` (``speed`` × real time; 0: as fast as possible)."""
    result = ReplayResult()
    started = time.perf_counter()
    pacer = Pacer(speed)
    for frame in frames:
        pacer.wait(frame.timestamp_s)
        response = client.snapshot(session_id, frame.snapshot)
        for agent in response.agents:
            if agent.status == "predicted" and agent.trajectory is not None:
                result.predictions[(agent.id, frame.frame)] = np.array(agent.trajectory)
    result.seconds = time.perf_counter() - started
    score(result, frames)
    return result


def score(result: ReplayResult, frames: Sequence[Frame]) -> None:
    """ADE/FDE of the predictions made where the agent had been seen at the previous
    ``OBSERVED_FRAMES`` frames and is seen at the next 12."""
    order = [f.frame for f in frames]
    seen = {f.frame: {a["id"]: a["position"] for a in f.snapshot["agents"]} for f in frames}
    index = {frame: i for i, frame in enumerate(order)}
    for (agent_id, frame), trajectory in result.predictions.items():
        i = index[frame]
        past = order[i - OBSERVED_FRAMES + 1:i + 1] if i >= OBSERVED_FRAMES - 1 else []
        future = order[i + 1:i + 1 + HORIZON_STEPS]
        if len(past) < OBSERVED_FRAMES or len(future) < len(trajectory):
            continue
        if not all(agent_id in seen[f] for f in [*past, *future[:len(trajectory)]]):
            continue
        truth = np.array([seen[f][agent_id] for f in future[:len(trajectory)]])
        ade, fde = displacement_errors(np.asarray(trajectory)[None, None], truth[None, None],
                                       np.ones((1, 1), dtype=bool))
        result.ade.append(float(ade[0]))
        result.fde.append(float(fde[0]))


def plot_replay(frames: Sequence[Frame], result: ReplayResult, out: Path,
                max_predictions: int = 40) -> Path:
    """Ground-truth tracks and a sample of the session's predictions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(8, 8))
    tracks: dict[str, list[list[float]]] = {}
    for f in frames:
        for agent in f.snapshot["agents"]:
            tracks.setdefault(agent["id"], []).append(agent["position"])
    for points in tracks.values():
        xy = np.array(points)
        axes.plot(xy[:, 0], xy[:, 1], color="0.6", linewidth=0.8)
    keys = sorted(result.predictions)[:: max(1, len(result.predictions) // max_predictions)]
    for key in keys:
        xy = result.predictions[key]
        axes.plot(xy[:, 0], xy[:, 1], color="tab:red", linewidth=1.0, alpha=0.8)
    axes.set_aspect("equal")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    summary = result.summary()
    axes.set_title(f"replay: {summary['scored']} scored predictions, ADE "
                   f"{summary['ade'] or float('nan'):.3f} m, FDE "
                   f"{summary['fde'] or float('nan'):.3f} m (truth grey, predicted red)")
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(figure)
    return out
