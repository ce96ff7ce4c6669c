"""The service's answers as what RViz and Foxglove draw: a ``visualization_msgs/MarkerArray``
per answered snapshot and a ``nav_msgs/Path`` per predicted person.

Markers, all in the snapshot's frame and at its stamp, by namespace:

- ``sfmgnet/path``: the person's predicted future as a LINE_STRIP from where they are now,
  opaque, in the person's colour.
- ``sfmgnet/modes``: each of their other futures (request ``modes`` > 1) as a thinner
  LINE_STRIP whose alpha is that future's probability.
- ``sfmgnet/goal``: a sphere at the IMM goal estimate.
- ``sfmgnet/force/<name>``: an ARROW per force at the first step (goal, obstacle, pedestrian,
  group, total), from the person, ``FORCE_ARROW_S2`` metres per m/s², in the viewer's colours;
  a zero force draws none.
- ``sfmgnet/label``: the person's id as text above them.

Ids are stable per person (a person's number is given at first sight and kept for the whole
replay; a mode's id is ``number * MAX_MODES + mode``), so each array replaces the last one's
markers; a marker that was shown and has no successor now (the person left, a force fell to
zero) is sent as DELETE. Every marker also has a lifetime, so nothing outlives a replay that
stops.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from clients.ros.messages import duration_msg, header, pose
from clients.ros.people import NS_PER_S
from clients.ros.types import message_class
from sfmgnet.contract import HORIZON_STEPS, MAX_MODES, PREDICTED_FORCES

NS_PATH, NS_MODES, NS_GOAL, NS_LABEL = ("sfmgnet/path", "sfmgnet/modes", "sfmgnet/goal",
                                        "sfmgnet/label")
NS_FORCE = "sfmgnet/force/"
#: Length of a force arrow per unit of acceleration [m per m/s², i.e. s²].
FORCE_ARROW_S2 = 2.0
#: Widths and sizes [m].
PATH_WIDTH_M, MODE_WIDTH_M, GOAL_DIAMETER_M, LABEL_HEIGHT_M = 0.08, 0.04, 0.3, 0.3
ARROW_SHAFT_M, ARROW_HEAD_M = 0.05, 0.12
#: Height of a label above the ground [m].
LABEL_Z_M = 1.0
#: A force below this draws no arrow [m/s²] (an exact zero: no obstacle, no group).
ZERO_FORCE_MPS2 = 1e-9
#: Each force's colour (RGB), the live viewer's (service/viewer/viewer.js).
FORCE_RGB = {"goal": (0.173, 0.627, 0.173), "obstacle": (0.498, 0.498, 0.498),
             "pedestrian": (1.0, 0.498, 0.055), "group": (0.580, 0.404, 0.741),
             "total": (0.839, 0.153, 0.157)}
#: People's colours, by number (none of them a force's colour).
PERSON_RGB = ((0.122, 0.467, 0.706), (0.549, 0.337, 0.294), (0.890, 0.467, 0.761),
              (0.737, 0.741, 0.133), (0.090, 0.745, 0.812))
#: Marker types and actions (visualization_msgs/Marker's constants).
ARROW, SPHERE, LINE_STRIP, TEXT = 0, 2, 4, 9
ADD, DELETE = 0, 2


def yaws(start: np.ndarray, trajectory: np.ndarray) -> np.ndarray:
    """(T,) heading of each step from the point before it [rad] (the last heading where a
    step has no length)."""
    steps = np.diff(np.vstack([start, trajectory]), axis=0)
    headings = np.arctan2(steps[:, 1], steps[:, 0])
    moving = np.hypot(steps[:, 0], steps[:, 1]) > 0
    for t in range(len(headings)):
        if not moving[t]:
            headings[t] = headings[t - 1] if t else 0.0
    return headings


class MarkerPainter:
    """Turns each answered snapshot into one MarkerArray and a Path per predicted person.

    Args:
        lifetime_s: how long a marker lasts without a successor [s].
    """

    def __init__(self, lifetime_s: float) -> None:
        self.numbers: dict[str, int] = {}
        self.lifetime_ns = round(lifetime_s * NS_PER_S)
        self.shown: set[tuple[str, int]] = set()
        classes = {name.rpartition("/")[2]: message_class(name) for name in (
            "visualization_msgs/msg/Marker", "visualization_msgs/msg/MarkerArray",
            "std_msgs/msg/ColorRGBA", "geometry_msgs/msg/Vector3", "nav_msgs/msg/Path",
            "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Pose",
            "geometry_msgs/msg/Point", "sensor_msgs/msg/CompressedImage",
            "visualization_msgs/msg/MeshFile")}
        self.classes = classes
        # What never changes, built once: the sizes and colours.
        vector, colour = classes["Vector3"], classes["ColorRGBA"]
        self.scales = {"path": vector(x=PATH_WIDTH_M, y=0.0, z=0.0),
                       "mode": vector(x=MODE_WIDTH_M, y=0.0, z=0.0),
                       "goal": vector(x=GOAL_DIAMETER_M, y=GOAL_DIAMETER_M, z=GOAL_DIAMETER_M),
                       "arrow": vector(x=ARROW_SHAFT_M, y=ARROW_HEAD_M, z=ARROW_HEAD_M),
                       "label": vector(x=0.0, y=0.0, z=LABEL_HEIGHT_M),
                       "none": vector(x=0.0, y=0.0, z=0.0)}
        self.person_colours = [(colour(r=r, g=g, b=b, a=1.0), colour(r=r, g=g, b=b, a=0.8))
                               for r, g, b in PERSON_RGB]
        self.force_colours = {name: colour(r=r, g=g, b=b, a=1.0)
                              for name, (r, g, b) in FORCE_RGB.items()}
        self.none_colour = colour(r=0.0, g=0.0, b=0.0, a=0.0)

    def number(self, agent_id: str) -> int:
        """The person's marker id: their order of first sight."""
        return self.numbers.setdefault(agent_id, len(self.numbers))

    def paint(self, stamp_ns: int, frame_id: str, now: Mapping[str, tuple[float, float]],
              response: Any) -> tuple[Any, list[Any]]:
        """The MarkerArray of ``response`` (a PredictionResponse) answering the snapshot
        whose positions were ``now`` (id → (x, y) [m]), and one ``nav_msgs/Path`` per
        predicted person in the answer's order: a pose per step stamped
        ``stamp + (k + 1) * step_s``, heading along the step."""
        common = _Common(self, header(stamp_ns, frame_id))
        step_ns = round(response.step_s * NS_PER_S)
        step_headers = [header(stamp_ns + (k + 1) * step_ns, frame_id)
                        for k in range(HORIZON_STEPS)]
        markers: list[Any] = []
        paths = []
        for agent in response.agents:
            if agent.status != "predicted" or agent.trajectory is None:
                continue
            n = self.number(agent.id)
            line = self._line(now[agent.id], agent.trajectory)
            markers.append(common.marker(NS_PATH, n, LINE_STRIP, self.scales["path"],
                                         self.person_colours[n % len(PERSON_RGB)][0],
                                         points=line))
            markers.extend(self._person(common, n, agent, line[0], now[agent.id]))
            paths.append(self._path(common.header, step_headers, line))
        return self._with_deletes(common, markers), paths

    def _line(self, here: tuple[float, float], trajectory: Any) -> list[Any]:
        """The points of a LINE_STRIP from ``here`` along ``trajectory`` [m]."""
        point_class = self.classes["Point"]
        return [point_class(x=x, y=y, z=0.0) for x, y in [here, *trajectory]]

    def _person(self, common: _Common, n: int, agent: Any, start: Any,
                here: tuple[float, float]) -> list[Any]:
        """A predicted person's other futures, goal, force arrows and label."""
        colour, faint = self.person_colours[n % len(PERSON_RGB)]
        colour_class = self.classes["ColorRGBA"]
        markers = []
        for m, mode in enumerate(agent.modes or []):
            alpha = colour_class(r=colour.r, g=colour.g, b=colour.b, a=mode.probability)
            markers.append(common.marker(NS_MODES, n * MAX_MODES + m, LINE_STRIP,
                                         self.scales["mode"], alpha,
                                         points=self._line(here, mode.trajectory)))
        if agent.goal is not None:
            markers.append(common.marker(NS_GOAL, n, SPHERE, self.scales["goal"], faint,
                                         at=agent.goal.position))
        point_class = self.classes["Point"]
        for name in PREDICTED_FORCES:
            fx, fy = (agent.forces or {}).get(name, [(0.0, 0.0)])[0]
            if math.hypot(fx, fy) < ZERO_FORCE_MPS2:
                continue
            tip = point_class(x=here[0] + FORCE_ARROW_S2 * fx, y=here[1] + FORCE_ARROW_S2 * fy,
                              z=0.0)
            markers.append(common.marker(NS_FORCE + name, n, ARROW, self.scales["arrow"],
                                         self.force_colours[name], points=[start, tip]))
        markers.append(common.marker(NS_LABEL, n, TEXT, self.scales["label"], colour,
                                     at=(*here, LABEL_Z_M), text=agent.id))
        return markers

    def _path(self, stamped: Any, step_headers: list[Any], line: list[Any]) -> Any:
        """The Path along ``line`` (its first point is now), a pose per step."""
        xy = np.array([(p.x, p.y) for p in line])
        # q = (0, 0, sin(ψ/2), cos(ψ/2)) of each step's heading ψ
        headings = yaws(xy[:1], xy[1:]) / 2
        quaternion = message_class("geometry_msgs/msg/Quaternion")
        pose_class, pose_stamped = self.classes["Pose"], self.classes["PoseStamped"]
        poses = [pose_stamped(header=step_header, pose=pose_class(
                     position=position, orientation=quaternion(x=0.0, y=0.0, z=z, w=w)))
                 for step_header, position, z, w in zip(
                     step_headers, line[1:], np.sin(headings).tolist(),
                     np.cos(headings).tolist(), strict=False)]
        return self.classes["Path"](header=stamped, poses=poses)

    def clear(self, stamp_ns: int, frame_id: str) -> Any:
        """A MarkerArray deleting every marker shown (a message with nobody in it)."""
        return self._with_deletes(_Common(self, header(stamp_ns, frame_id)), [])

    def _with_deletes(self, common: _Common, markers: list[Any]) -> Any:
        now_shown = {(m.ns, m.id) for m in markers}
        gone = sorted(self.shown - now_shown)
        self.shown = now_shown
        deletes = [common.delete(ns, marker_id) for ns, marker_id in gone]
        return self.classes["MarkerArray"](markers=deletes + markers)


class _Common:
    """What every marker of one array shares, built once (the array of a 20-person snapshot
    has a few hundred markers)."""

    def __init__(self, painter: MarkerPainter, stamped: Any) -> None:
        classes = painter.classes
        self.marker_class = classes["Marker"]
        self.header = stamped
        self.identity = pose(0.0, 0.0)
        self.lifetime = duration_msg(painter.lifetime_ns)
        empty = np.zeros(0, dtype=np.uint8)
        self.texture = classes["CompressedImage"](header=stamped, format="", data=empty)
        self.mesh = classes["MeshFile"](filename="", data=empty)
        self.none_scale, self.none_colour = painter.scales["none"], painter.none_colour

    def marker(self, ns: str, marker_id: int, kind: int, scale: Any, colour: Any,
               points: list[Any] | None = None, at: tuple[float, ...] | None = None,
               text: str = "", action: int = ADD) -> Any:
        placed = self.identity if at is None else self._at(at)
        return self.marker_class(
            header=self.header, ns=ns, id=marker_id, type=kind, action=action, pose=placed,
            scale=scale, color=colour, lifetime=self.lifetime, frame_locked=False,
            points=points or [], colors=[], texture_resource="", texture=self.texture,
            uv_coordinates=[], text=text, mesh_resource="", mesh_file=self.mesh,
            mesh_use_embedded_materials=False)

    def _at(self, at: tuple[float, ...]) -> Any:
        placed = pose(float(at[0]), float(at[1]))
        if len(at) > 2:
            placed.position.z = float(at[2])
        return placed

    def delete(self, ns: str, marker_id: int) -> Any:
        return self.marker(ns, marker_id, ARROW, self.none_scale, self.none_colour,
                           action=DELETE)
