"""One moment of a predictions bag drawn from its own messages, top-down, the way RViz shows
them: the markers as a viewer holds them at that moment (every MarkerArray up to it applied,
ADD replacing by namespace and id, DELETE removing, expired lifetimes gone), the people of the
input topic with the last few seconds of their tracks, the Paths' stamped poses as dots."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from clients.ros.bag_in import InputBag
from clients.ros.bag_out import MARKERS_TOPIC, PATHS_TOPIC
from clients.ros.markers import (
    ARROW,
    DELETE,
    FORCE_RGB,
    LINE_STRIP,
    NS_FORCE,
    NS_GOAL,
    NS_MODES,
    NS_PATH,
    SPHERE,
    TEXT,
)
from clients.ros.people import NS_PER_S, Observation, stamp_ns
from clients.ros.types import MARKER_ARRAY, PATH, BagError, typestore

#: Track history drawn behind each person [s].
HISTORY_S = 3.2


def _read(path: Path, topic: str) -> tuple[list[tuple[int, Observation]], list[tuple[int, Any]],
                                             list[tuple[int, Any]]]:
    """The bag's people, MarkerArrays and Paths, each with its receive time [ns]."""
    store = typestore()
    seen, arrays, paths = [], [], []
    with InputBag(path, topic) as bag:
        for message in bag.messages():
            topic_name = message.connection.topic
            if bag.is_replayed(message):
                try:
                    seen.append((message.log_time_ns, bag.decode(message)))
                except ValueError:
                    continue
            elif topic_name == MARKERS_TOPIC:
                arrays.append((message.log_time_ns,
                               store.deserialize_cdr(message.raw, MARKER_ARRAY)))
            elif topic_name == PATHS_TOPIC:
                paths.append((message.log_time_ns, store.deserialize_cdr(message.raw, PATH)))
    if not arrays:
        raise BagError(f"bag: {path} has no {MARKERS_TOPIC} (write one with replay "
                       "--write-bag)")
    if not seen:
        raise BagError(f"topic: no message of {topic} in {path} could be decoded")
    return seen, arrays, paths


def markers_at(arrays: list[tuple[int, Any]], log_time_ns: int) -> dict[tuple[str, int], Any]:
    """What a viewer shows at ``log_time_ns``: each (ns, id)'s last marker, unless deleted
    or past its lifetime (a zero lifetime lasts for ever)."""
    state: dict[tuple[str, int], Any] = {}
    for received, array in arrays:
        if received > log_time_ns:
            break
        for marker in array.markers:
            if marker.action == DELETE:
                state.pop((marker.ns, marker.id), None)
            else:
                state[(marker.ns, marker.id)] = marker
    alive = {}
    for key, marker in state.items():
        lifetime_ns = marker.lifetime.sec * NS_PER_S + marker.lifetime.nanosec
        if lifetime_ns == 0 or stamp_ns(marker.header.stamp) + lifetime_ns >= log_time_ns:
            alive[key] = marker
    return alive


def plot_bag(path: Path, out: Path, at_s: float | None = None, topic: str = "/people") -> Path:
    """Draw the bag at ``path`` at the input message nearest ``at_s`` [s of its stamps]
    (default: the middle one) into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seen, arrays, paths = _read(path, topic)
    stamps = np.array([s.timestamp_s for _, s in seen])
    chosen = len(seen) // 2 if at_s is None else int(np.argmin(np.abs(stamps - at_s)))
    log_time_ns, now = seen[chosen]
    figure, axes = plt.subplots(figsize=(9, 8))
    tracks: dict[str, list[list[float]]] = {}
    for _, s in seen[:chosen + 1]:
        if s.timestamp_s >= now.timestamp_s - HISTORY_S:
            for agent_id, xy in zip(s.ids, s.positions.tolist(), strict=True):
                tracks.setdefault(agent_id, []).append(xy)
    for agent_id in now.ids:
        xy = np.array(tracks[agent_id])
        axes.plot(xy[:, 0], xy[:, 1], color="0.55", linewidth=1.0)
    axes.scatter(now.positions[:, 0], now.positions[:, 1], s=30, color="black", zorder=5,
                 label=f"{topic} (the last {HISTORY_S:g} s grey)")
    _draw_markers(axes, markers_at(arrays, log_time_ns))
    steps = np.array([[p.pose.position.x, p.pose.position.y] for t, message in paths
                      if t == log_time_ns for p in message.poses]).reshape(-1, 2)
    axes.scatter(steps[:, 0], steps[:, 1], s=6, color="black", zorder=4,
                 label=f"{PATHS_TOPIC}: a pose per 0.4 s step")
    _legend(axes)
    axes.set_aspect("equal")
    axes.set_xlabel(f"x [m] ({now.frame_id or 'no frame'})")
    axes.set_ylabel("y [m]")
    axes.set_title(f"{path.name} at {now.timestamp_s:.2f} s: {len(now.ids)} people, "
                   f"{MARKERS_TOPIC} as a viewer holds it")
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(figure)
    return out


def _draw_markers(axes: Any, markers: dict[tuple[str, int], Any]) -> None:
    for _, marker in sorted(markers.items(), key=lambda item: item[0][0]):
        colour = (marker.color.r, marker.color.g, marker.color.b, marker.color.a)
        if marker.type == LINE_STRIP:
            xy = np.array([[p.x, p.y] for p in marker.points])
            axes.plot(xy[:, 0], xy[:, 1], color=colour, linewidth=40 * marker.scale.x)
        elif marker.type == ARROW:
            (x0, y0), (x1, y1) = [(p.x, p.y) for p in marker.points]
            axes.annotate("", xy=(x1, y1), xytext=(x0, y0), arrowprops={
                "arrowstyle": "-|>", "color": colour, "linewidth": 1.5})
        elif marker.type == SPHERE:
            axes.scatter([marker.pose.position.x], [marker.pose.position.y], s=60,
                         color=colour, marker="*")
        elif marker.type == TEXT:
            axes.annotate(marker.text, (marker.pose.position.x, marker.pose.position.y),
                          xytext=(4, 4), textcoords="offset points", fontsize=7, color=colour)


def _legend(axes: Any) -> None:
    """The markers' kinds beside the two entries drawn with labels."""
    from matplotlib.lines import Line2D

    handles, _ = axes.get_legend_handles_labels()
    grey = (0.3, 0.3, 0.3)
    handles += [Line2D([], [], color=grey, linewidth=3, label=f"{NS_PATH}: the future"),
                Line2D([], [], color=grey, alpha=0.3, linewidth=1.5,
                       label=f"{NS_MODES}: other futures, alpha = probability"),
                Line2D([], [], color=grey, marker="*", linestyle="", markersize=9,
                       label=f"{NS_GOAL}: the goal estimate")]
    handles += [Line2D([], [], color=rgb, linewidth=1.5, label=f"{NS_FORCE}{name} (arrow)")
                for name, rgb in FORCE_RGB.items()]
    axes.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
