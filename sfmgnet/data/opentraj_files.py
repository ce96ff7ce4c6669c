"""The files of one OpenTraj recording, read one by one: tracks, groups, destinations, the
obstacle map, the homography and a reference image's outline. Every real-world quirk listed in
the data README is survived with a logged warning (one per kind and file), never a crash:
blank, ragged or non-numeric lines, NaN or infinite values, duplicate annotations, a count on
the first line of ``groups.txt``, an id twice in one group or in two groups, group ids that
never appear in the tracks, placeholder destinations far outside the scene, malformed or
missing maps, degenerate segments and negative radii. sfmgnet/data/opentraj.py assembles
them into scenes."""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from typing import Literal

import numpy as np

from sfmgnet.contract import ANNOTATION_STEP_S
from sfmgnet.data.base import Tracks

logger = logging.getLogger("sfmgnet.data.opentraj")

TrackFormat = Literal["obsmat", "frame_id_x_y"]

#: Destinations with a coordinate beyond this are placeholders (the files use e.g. 1e5 m) [m].
PLACEHOLDER_COORDINATE_M = 1_000.0
#: Destinations farther than this outside the tracks' bounding box are clipped onto the box
#: grown by this margin: they still say which way the exit lies [m].
DESTINATION_MARGIN_M = 5.0


class _Quirks:
    """Counts what a reader had to skip or fix in one file and logs one warning per kind."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.counts: Counter[str] = Counter()
        self.examples: dict[str, str] = {}

    def add(self, kind: str, example: str = "", count: int = 1) -> None:
        self.counts[kind] += count
        self.examples.setdefault(kind, example)

    def report(self) -> tuple[str, ...]:
        notes = []
        for kind, count in self.counts.items():
            example = self.examples[kind]
            note = f"{self.path.name}: {kind} ({count}x" + (f", e.g. {example!r})" if example
                                                            else ")")
            logger.warning("%s: %s", self.path, note.split(": ", 1)[1])
            notes.append(note)
        return tuple(notes)


def _read_text(path: Path, quirks: _Quirks) -> list[str]:
    try:
        return path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as error:
        quirks.add("unreadable file", str(error))
        return []


def _infer_stride(frame: np.ndarray, agent_id: np.ndarray) -> int:
    """Frames per annotation step: the most common gap between an agent's successive frames."""
    order = np.lexsort((frame, agent_id))
    f, a = frame[order], agent_id[order]
    gaps = np.diff(f)[np.diff(a) == 0]
    gaps = gaps[gaps > 0]
    if len(gaps) == 0:
        return 1
    values, counts = np.unique(gaps, return_counts=True)
    return int(values[np.argmax(counts)])


def read_tracks(path: Path, track_format: TrackFormat = "obsmat",
                step_s: float = ANNOTATION_STEP_S) -> tuple[Tracks, tuple[str, ...]]:
    """Read ``obsmat.txt`` (``frame id x z y vx vz vy``) or a 4-column ``frame id x y`` file.

    Ragged, non-numeric and non-finite rows are skipped; of duplicate (frame, id) rows the first
    is kept; frames off the annotation grid are dropped. Each kind is warned about once.

    Returns:
        (tracks, notes): notes say what was skipped.
    """
    quirks = _Quirks(path)
    columns = 8 if track_format == "obsmat" else 4
    lines = _read_text(path, quirks)
    rows = _well_formed_rows(lines, columns, track_format)
    if rows is None:
        rows = _usable_rows(lines, columns, track_format, quirks)
    if len(rows) == 0:
        quirks.add("no usable rows")
        notes = quirks.report()
        empty = Tracks(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)), 1, step_s)
        return empty, notes
    table = np.asarray(rows, dtype=np.float64)
    frame = table[:, 0].astype(np.int64)
    agent_id = table[:, 1].astype(np.int64)
    position = table[:, 2:4]
    _, first = np.unique(np.stack([frame, agent_id], 1), axis=0, return_index=True)
    if len(first) < len(frame):
        quirks.add("duplicate (frame, id) rows, first kept", count=len(frame) - len(first))
        keep = np.sort(first)
        frame, agent_id, position = frame[keep], agent_id[keep], position[keep]
    stride = _infer_stride(frame, agent_id)
    # Frame numbers need not share one grid across agents (seq_eth's offsets shift between
    # stretches of the recording); within one agent every gap must be whole steps.
    by_agent = np.lexsort((frame, agent_id))
    gaps = np.diff(frame[by_agent])[np.diff(agent_id[by_agent]) == 0]
    if (off_grid := int((gaps % stride != 0).sum())):
        quirks.add(f"gap between an agent's frames not a multiple of the stride {stride}",
                   count=off_grid)
    order = np.lexsort((agent_id, frame))
    tracks = Tracks(frame[order], agent_id[order], position[order], stride, step_s)
    return tracks, quirks.report()


def _well_formed_rows(lines: list[str], columns: int, track_format: TrackFormat
                      ) -> np.ndarray | None:
    """(N, 4) ``frame id x y`` of a file whose every line is a row of ``columns`` finite numbers
    with whole frames and ids, parsed at once; None if any line is not (blank, ragged,
    non-numeric, ...): :func:`_usable_rows` then reads it line by line and says why."""
    fields = [line.split() for line in lines]
    if not fields or any(len(f) != columns for f in fields):
        return None
    try:
        table = np.array(fields, dtype=np.float64)
    except ValueError:
        return None
    table = table[:, [0, 1, 2, 4 if track_format == "obsmat" else 3]]
    if not np.isfinite(table).all() or (table[:, :2] != np.round(table[:, :2])).any():
        return None
    return table


def _usable_rows(lines: list[str], columns: int, track_format: TrackFormat, quirks: _Quirks
                 ) -> list[tuple[float, float, float, float]]:
    """``frame id x y`` of every usable line, each kind of unusable one noted in ``quirks``."""
    rows: list[tuple[float, float, float, float]] = []
    for number, line in enumerate(lines, start=1):
        fields = line.split()
        if not fields:
            quirks.add("blank line", f"line {number}")
            continue
        if len(fields) != columns:
            quirks.add(f"ragged row (expected {columns} columns)", f"line {number}: {line[:60]}")
            continue
        try:
            values = [float(v) for v in fields]
        except ValueError:
            quirks.add("non-numeric row", f"line {number}: {line[:60]}")
            continue
        frame, agent, x = values[0], values[1], values[2]
        y = values[4] if track_format == "obsmat" else values[3]
        if not all(math.isfinite(v) for v in (frame, agent, x, y)):
            quirks.add("non-finite value", f"line {number}")
            continue
        if frame != round(frame) or agent != round(agent):
            quirks.add("non-integer frame or id", f"line {number}")
            continue
        rows.append((frame, agent, x, y))
    return rows


def read_groups(path: Path, known_ids: set[int]) -> tuple[tuple[tuple[int, ...], ...],
                                                         tuple[str, ...]]:
    """Read ``groups.txt``: one group per line, member ids separated by whitespace.

    A single number on the first line is a count and is skipped; an id twice on a line is kept
    once; an id already in an earlier group stays there; ids absent from the tracks are dropped;
    groups left with fewer than two members are dropped.
    """
    quirks = _Quirks(path)
    groups: list[tuple[int, ...]] = []
    seen: set[int] = set()
    first_content = True
    for number, line in enumerate(_read_text(path, quirks), start=1):
        fields = line.split()
        if not fields:
            quirks.add("blank line", f"line {number}")
            continue
        ids: list[int] = []
        for token in fields:
            try:
                value = float(token)
            except ValueError:
                quirks.add("non-numeric id", f"line {number}: {token}")
                continue
            if not math.isfinite(value) or value != round(value):
                quirks.add("non-integer id", f"line {number}: {token}")
                continue
            ids.append(int(value))
        if first_content and len(fields) == 1:
            first_content = False
            quirks.add("first line is a count, skipped", f"line {number}: {line.strip()}")
            continue
        first_content = False
        unique = list(dict.fromkeys(ids))
        if len(unique) < len(ids):
            quirks.add("id repeated within a group", f"line {number}")
        members = []
        for member in unique:
            if member not in known_ids:
                quirks.add("id never seen in the tracks, dropped", f"line {number}: {member}")
            elif member in seen:
                quirks.add("id already in another group, kept in the first",
                           f"line {number}: {member}")
            else:
                members.append(member)
        if len(members) >= 2:
            groups.append(tuple(members))
            seen.update(members)
        elif unique:
            quirks.add("group with fewer than two usable members, dropped", f"line {number}")
    return tuple(groups), quirks.report()


def _read_point_lines(path: Path, quirks: _Quirks) -> list[tuple[int, float, float]]:
    """``(line number, a, b)`` for every line of two finite numbers; the rest is noted."""
    points = []
    for number, line in enumerate(_read_text(path, quirks), start=1):
        fields = line.split()
        if not fields:
            continue
        try:
            first, second = (float(v) for v in fields[:2])
        except ValueError:
            quirks.add("unreadable line", f"line {number}: {line[:60]}")
            continue
        if len(fields) != 2:
            quirks.add("extra columns ignored", f"line {number}")
        if not (math.isfinite(first) and math.isfinite(second)):
            quirks.add("non-finite point", f"line {number}")
            continue
        points.append((number, first, second))
    return points


def read_destinations(path: Path, tracks: Tracks) -> tuple[np.ndarray, tuple[str, ...]]:
    """Read ``destinations.txt`` (``x y`` per line); placeholders are dropped and far points
    clipped onto the tracks' bounding box grown by ``DESTINATION_MARGIN_M``."""
    quirks = _Quirks(path)
    points = []
    for number, x, y in _read_point_lines(path, quirks):
        if max(abs(x), abs(y)) > PLACEHOLDER_COORDINATE_M:
            quirks.add("placeholder destination ignored", f"line {number}: {x:g} {y:g}")
            continue
        points.append((x, y))
    destinations = np.array(points, dtype=np.float64).reshape(-1, 2)
    if len(destinations) and len(tracks):
        low = tracks.position.min(axis=0) - DESTINATION_MARGIN_M
        high = tracks.position.max(axis=0) + DESTINATION_MARGIN_M
        clipped = np.clip(destinations, low, high)
        for before, after in zip(destinations, clipped, strict=True):
            if not np.array_equal(before, after):
                quirks.add("destination far outside the scene clipped",
                           f"({before[0]:g}, {before[1]:g}) -> ({after[0]:.2f}, {after[1]:.2f})")
        destinations = clipped
    return destinations, quirks.report()


def _float_attributes(element: ET.Element, names: tuple[str, ...]) -> tuple[float, ...] | None:
    try:
        values = tuple(float(element.attrib[name]) for name in names)
    except (KeyError, ValueError):
        return None
    return values if all(math.isfinite(v) for v in values) else None


def read_map(path: Path) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Read ``map.xml``: ``<Line x1 y1 x2 y2>`` segments and ``<Circle x y radius>`` circles in
    world metres (any XML namespace). Degenerate segments and non-positive radii are dropped.

    Returns:
        (segments (M, 2, 2), circles (C, 3), notes).
    """
    quirks = _Quirks(path)
    segments: list[tuple[tuple[float, float], tuple[float, float]]] = []
    circles: list[tuple[float, float, float]] = []
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as error:
        quirks.add("unreadable map, no obstacles used", str(error))
        return np.zeros((0, 2, 2)), np.zeros((0, 3)), quirks.report()
    for element in root.iter():
        tag = element.tag.rsplit("}", 1)[-1].lower()
        if tag == "line":
            values = _float_attributes(element, ("x1", "y1", "x2", "y2"))
            if values is None:
                quirks.add("line without four finite coordinates", str(element.attrib))
            elif values[:2] == values[2:]:
                quirks.add("degenerate segment dropped", str(element.attrib))
            else:
                segments.append(((values[0], values[1]), (values[2], values[3])))
        elif tag == "circle":
            values = _float_attributes(element, ("x", "y", "radius"))
            if values is None:
                quirks.add("circle without finite x, y, radius", str(element.attrib))
            elif values[2] <= 0:
                quirks.add("circle with non-positive radius dropped", str(element.attrib))
            else:
                circles.append(values)
    return (np.array(segments, dtype=np.float64).reshape(-1, 2, 2),
            np.array(circles, dtype=np.float64).reshape(-1, 3), quirks.report())


def read_homography(path: Path) -> tuple[np.ndarray | None, tuple[str, ...]]:
    """Read ``H.txt``, a 3×3 matrix from image pixels to world metres, or None if malformed.

    The pixel vector it takes is ``(row, col, 1)`` (checked by drawing eth and zara01 tracks
    over their reference images): see :func:`pixels_to_world`.
    """
    quirks = _Quirks(path)
    try:
        matrix = np.array([[float(v) for v in line.split()]
                           for line in _read_text(path, quirks) if line.strip()])
    except ValueError as error:
        matrix = None
        quirks.add("unreadable homography", str(error))
    if matrix is not None and (matrix.shape != (3, 3) or not np.isfinite(matrix).all()
                               or abs(np.linalg.det(matrix)) < 1e-15):
        quirks.add("homography is not an invertible 3x3 matrix", str(matrix.shape))
        matrix = None
    return matrix, quirks.report()


def pixels_to_world(homography: np.ndarray, col_row: np.ndarray) -> np.ndarray:
    """Image points ``(col, row)`` (N, 2) to world metres (N, 2) through ``H.txt``."""
    # world ~ H · (row, col, 1)ᵀ
    pixel = np.c_[col_row[:, 1], col_row[:, 0], np.ones(len(col_row))]
    world = pixel @ homography.T
    return world[:, :2] / world[:, 2:]


def world_to_pixels(homography: np.ndarray, world: np.ndarray) -> np.ndarray:
    """World metres (N, 2) to image points ``(col, row)`` (N, 2): the inverse of
    :func:`pixels_to_world`."""
    pixel = np.c_[world, np.ones(len(world))] @ np.linalg.inv(homography).T
    pixel = pixel[:, :2] / pixel[:, 2:]
    return pixel[:, ::-1]


def read_image_outline(path: Path, homography: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    """Read an obstacle outline in image pixels (``col row`` per line, a polyline) and return
    its consecutive point pairs as world segments (M, 2, 2)."""
    quirks = _Quirks(path)
    points = [(col, row) for _, col, row in _read_point_lines(path, quirks)]
    if len(points) < 2:
        quirks.add("fewer than two outline points, no obstacles from it")
        return np.zeros((0, 2, 2)), quirks.report()
    world = pixels_to_world(homography, np.array(points))
    segments = np.stack([world[:-1], world[1:]], axis=1)
    keep = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=-1) > 0
    if not keep.all():
        quirks.add("repeated outline point dropped", count=int((~keep).sum()))
    return segments[keep], quirks.report()
