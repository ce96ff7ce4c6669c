"""A real recording as a ROS 2 bag of ``people_msgs/People``: what a people tracker on a robot
would have published, to start from without a robot (``sfmgnet export-bag``).

One message per annotated frame (the scene's annotation rate, 2.5 Hz for ETH and UCY), or at
``rate_hz`` with every track linearly interpolated between its annotations (a track is not
bridged across a gap longer than ``MAX_GAP_STEPS`` annotation steps). Each message: header
stamp = the frame's time (frame number × frame period from clock zero, to the microsecond:
the times ``replay --scene`` sends) = the bag's receive time; ``frame_id`` the scene's ground
frame; each person's ``name`` their id, ``position`` [m], ``velocity`` the backward
difference from their previous message [m/s] (zero at first sight), ``reliability`` 1, and
their group (the recording's groups, where two or more members are present) as the tag
``group``. Walls and exits have no place in ``People`` and are not
written.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin

from clients.replay import Frame, present_groups
from clients.ros.bag_out import open_writer
from clients.ros.messages import header, point, serialize
from clients.ros.people import GROUP_TAG, NS_PER_S
from clients.ros.types import PEOPLE, message_class, typestore
from sfmgnet.data.base import Recording

#: The topic people trackers publish on.
DEFAULT_TOPIC = "/people"
#: RViz's default fixed frame, so a viewer shows the bag without a transform.
DEFAULT_FRAME_ID = "map"
#: Interpolation stops at gaps longer than this many annotation steps.
MAX_GAP_STEPS = 1.5


def resampled_frames(recording: Recording, rate_hz: float, frame_id: str = DEFAULT_FRAME_ID
                     ) -> list[Frame]:
    """Snapshots every ``1 / rate_hz`` s from the first annotated time to the last, each
    track linearly interpolated between annotations no more than ``MAX_GAP_STEPS`` apart.
    ``Frame.frame`` is the index on that grid; times are whole nanoseconds."""
    if not rate_hz > 0:
        raise ValueError(f"rate_hz: must be > 0, got {rate_hz}")
    tracks = recording.tracks
    times_s = tracks.frame * (tracks.step_s / tracks.frame_stride)
    grid_ns = np.arange(round(times_s.min() * NS_PER_S), round(times_s.max() * NS_PER_S) + 1,
                        round(NS_PER_S / rate_hz), dtype=np.int64)
    grid_s = grid_ns / NS_PER_S
    seen: list[dict[str, list[float]]] = [{} for _ in grid_ns]
    for agent in dict.fromkeys(tracks.agent_id.tolist()):  # in order of first appearance
        rows = np.flatnonzero(tracks.agent_id == agent)
        rows = rows[np.argsort(times_s[rows], kind="stable")]
        t, xy = times_s[rows], tracks.position[rows]
        inside = np.flatnonzero((grid_s >= t[0]) & (grid_s <= t[-1]))
        after = np.clip(np.searchsorted(t, grid_s[inside], side="right"), 1, len(t) - 1)
        gap = t[after] - t[after - 1]
        bridged = (gap <= MAX_GAP_STEPS * tracks.step_s) | (grid_s[inside] == t[after - 1])
        # p(t) = p_j + (t - t_j) / (t_{j+1} - t_j) · (p_{j+1} - p_j)
        share = np.where(gap > 0, (grid_s[inside] - t[after - 1]) / np.where(gap > 0, gap, 1),
                         0.0)[:, None]
        positions = xy[after - 1] + share * (xy[after] - xy[after - 1])
        for k, position in zip(inside[bridged].tolist(), positions[bridged].tolist(),
                               strict=True):
            seen[k][str(int(agent))] = position
    frames = []
    for k, agents in enumerate(seen):
        if not agents:
            continue
        snapshot = {"timestamp": float(grid_s[k]), "frame_id": frame_id,
                    "agents": [{"id": i, "position": p} for i, p in agents.items()],
                    "groups": present_groups(recording, set(agents))}
        frames.append(Frame(k, float(grid_s[k]), snapshot))
    return frames


def people_messages(frames: Sequence[Frame]) -> list[tuple[int, Any]]:
    """(stamp [ns], ``people_msgs/People``) of each frame, in the frame's ``frame_id`` (see
    the module docstring)."""
    people, person = message_class(PEOPLE), message_class("people_msgs/msg/Person")
    last: dict[str, tuple[float, float, float]] = {}  # id -> (t [s], x, y) [m]
    messages = []
    for frame in frames:
        stamp_ns = round(frame.timestamp_s * NS_PER_S)
        group_of = {member: str(g) for g, members in enumerate(frame.snapshot["groups"])
                    for member in members}
        persons = []
        for agent in frame.snapshot["agents"]:
            (x, y), agent_id = agent["position"], agent["id"]
            vx = vy = 0.0
            if agent_id in last:  # v = (p - p_prev) / (t - t_prev)
                t0, x0, y0 = last[agent_id]
                vx, vy = (x - x0) / (frame.timestamp_s - t0), (y - y0) / (frame.timestamp_s - t0)
            last[agent_id] = (frame.timestamp_s, x, y)
            tagged = agent_id in group_of
            persons.append(person(
                name=agent_id, position=point(x, y), velocity=point(vx, vy), reliability=1.0,
                tagnames=[GROUP_TAG] if tagged else [],
                tags=[group_of[agent_id]] if tagged else []))
        stamped = header(stamp_ns, frame.snapshot["frame_id"])
        messages.append((stamp_ns, people(header=stamped, people=persons)))
    return messages


def export_bag(frames: Sequence[Frame], out: Path, topic: str = DEFAULT_TOPIC,
               storage: StoragePlugin = StoragePlugin.MCAP) -> int:
    """Write ``frames`` as a bag of ``people_msgs/People`` on ``topic``; the message count.

    Raises:
        BagError: ``out`` exists or cannot be made.
    """
    writer = open_writer(out, storage, parameter="out")
    try:
        connection = writer.add_connection(topic, PEOPLE, typestore=typestore())
        messages = people_messages(frames)
        for stamp_ns, message in messages:
            writer.write(connection, stamp_ns, serialize(message))
    finally:
        writer.close()
    return len(messages)
