"""The ETH and UCY scenes in the folder layout of the OpenTraj collection: which files make
each scene, and the scene assembled from them (each file is read by
sfmgnet/data/opentraj_files.py, which survives the data's quirks).

Scene facts (which files make a scene, which maps are known not to line up) are the named
constants below, each with the reason it is there.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sfmgnet.data.base import Recording, Scene, SceneUnavailableError, Tracks
from sfmgnet.data.opentraj_files import (
    TrackFormat,
    read_destinations,
    read_groups,
    read_homography,
    read_image_outline,
    read_map,
    read_tracks,
)

logger = logging.getLogger(__name__)


#: A map is not used when more than this share of annotated steps crosses one of its segments:
#: walls that people walk through are in another frame.
MAX_WALL_CROSSING_SHARE = 0.01


@dataclass(frozen=True)
class RecordingSpec:
    """Where one recording's files lie under the data root (paths relative to it).

    Attributes:
        map_in_track_frame: False when the map and destinations are known to be in another
            coordinate frame than the tracks; they are then not used.
        image_outline: a polyline of obstacle outline points in image pixels ``(col, row)``
            (``static.txt``), brought into the tracks' frame through the homography.
    """

    name: str
    tracks: str
    track_format: TrackFormat = "obsmat"
    groups: str | None = None
    map: str | None = None
    destinations: str | None = None
    homography: str | None = None
    reference_image: str | None = None
    map_in_track_frame: bool = True
    image_outline: str | None = None


def _eth_ucy_folder(name: str, folder: str, map_in_track_frame: bool = True,
                    image_outline: str | None = None) -> RecordingSpec:
    return RecordingSpec(
        name=name,
        tracks=f"{folder}/obsmat.txt",
        groups=f"{folder}/groups.txt",
        map=f"{folder}/map.xml",
        destinations=f"{folder}/destinations.txt",
        homography=f"{folder}/H.txt",
        reference_image=f"{folder}/reference.png",
        map_in_track_frame=map_in_track_frame,
        image_outline=f"{folder}/{image_outline}" if image_outline else None,
    )


#: The scenes by name. ``univ`` is students01 + students03, two recordings kept apart (their
#: coordinate frames and id ranges differ). zara01's map.xml and destinations.txt are in the
#: frame zara02's tracks use (its tracks span y 5–20 m, its map −15–11.5 m), so zara01 is
#: evaluated without them; its obstacles come instead from static.txt, the outline of the
#: shop front and the parked car in image pixels, projected through H.txt (0.02% of its
#: annotated steps cross that outline, against 0% for eth's own map).
SCENES: dict[str, tuple[RecordingSpec, ...]] = {
    "eth": (_eth_ucy_folder("seq_eth", "ETH/seq_eth"),),
    "hotel": (_eth_ucy_folder("seq_hotel", "ETH/seq_hotel"),),
    "zara01": (_eth_ucy_folder("zara01", "UCY/zara01", map_in_track_frame=False,
                               image_outline="static.txt"),),
    "zara02": (_eth_ucy_folder("zara02", "UCY/zara02"),),
    "univ": (
        RecordingSpec("students01", "UCY/students01/students001.txt", "frame_id_x_y"),
        RecordingSpec(
            "students03", "UCY/students03/obsmat.txt", groups="UCY/students03/groups.txt",
            homography="UCY/students03/H.txt", reference_image="UCY/students03/reference.png",
        ),
    ),
}


def wall_crossing_share(tracks: Tracks, segments: np.ndarray) -> float:
    """Share of annotated steps (successive annotations of one agent) that cross a segment."""
    if len(segments) == 0 or len(tracks) < 2:
        return 0.0
    order = np.lexsort((tracks.frame, tracks.agent_id))
    agent, frame, pos = tracks.agent_id[order], tracks.frame[order], tracks.position[order]
    step = (agent[1:] == agent[:-1]) & (frame[1:] - frame[:-1] == tracks.frame_stride)
    p, q = pos[:-1][step], pos[1:][step]
    if len(p) == 0:
        return 0.0
    a, b = segments[None, :, 0, :], segments[None, :, 1, :]
    p, q = p[:, None, :], q[:, None, :]

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    crosses = ((cross(b - a, p - a) * cross(b - a, q - a) < 0)
               & (cross(q - p, a - p) * cross(q - p, b - p) < 0)).any(axis=1)
    return float(crosses.mean())


def read_recording(root: Path, spec: RecordingSpec) -> Recording:
    """Read one recording; optional files that are missing are noted, not fatal."""
    tracks_path = root / spec.tracks
    if not tracks_path.is_file():
        raise SceneUnavailableError(f"{tracks_path} not found")
    tracks, notes = read_tracks(tracks_path, spec.track_format)
    recording = Recording(name=spec.name, tracks=tracks)
    all_notes = list(notes)

    def optional(relative: str | None, what: str) -> Path | None:
        if relative is None:
            return None
        path = root / relative
        if not path.is_file():
            message = f"{spec.name}: {what} {relative} missing, going on without it"
            logger.warning(message)
            all_notes.append(message)
            return None
        return path

    if path := optional(spec.groups, "groups file"):
        groups, notes = read_groups(path, set(np.unique(tracks.agent_id).tolist()))
        recording = replace(recording, groups=groups)
        all_notes += notes
    homography = None
    if path := optional(spec.homography, "homography"):
        homography, notes = read_homography(path)
        recording = replace(recording, homography=homography)
        all_notes += notes
    segments, circles = np.zeros((0, 2, 2)), np.zeros((0, 3))
    if path := optional(spec.map, "map"):
        segments, circles, notes = read_map(path)
        all_notes += notes
        if not spec.map_in_track_frame:
            note = (f"{spec.name}: map.xml is in another frame than the tracks (a known fact "
                    "of this scene), its obstacles not used")
            logger.warning(note)
            all_notes.append(note)
            segments, circles = np.zeros((0, 2, 2)), np.zeros((0, 3))
    if spec.image_outline and (path := optional(spec.image_outline, "obstacle outline")):
        if homography is None:
            note = f"{spec.name}: no homography to place {spec.image_outline}, not used"
            logger.warning(note)
            all_notes.append(note)
        else:
            outline, notes = read_image_outline(path, homography)
            segments = np.concatenate([segments, outline])
            all_notes += notes
    crossing = wall_crossing_share(tracks, segments)
    if crossing > MAX_WALL_CROSSING_SHARE:
        note = (f"{spec.name}: {crossing:.1%} of annotated steps cross an obstacle segment, so "
                "the obstacles are not in the tracks' frame; none used")
        logger.warning(note)
        all_notes.append(note)
    else:
        recording = replace(recording, segments=segments, circles=circles)
    if path := optional(spec.destinations, "destinations file"):
        if spec.map_in_track_frame:
            destinations, notes = read_destinations(path, tracks)
            recording = replace(recording, destinations=destinations)
            all_notes += notes
        else:
            note = (f"{spec.name}: destinations.txt is in the map's frame, not the tracks'; "
                    "destinations not used")
            logger.warning(note)
            all_notes.append(note)
    if spec.reference_image and (root / spec.reference_image).is_file():
        recording = replace(recording, reference_image=root / spec.reference_image)
    return replace(recording, notes=tuple(all_notes))


def load_scene(root: Path, name: str) -> Scene:
    """Read scene ``name`` under ``root``.

    Raises:
        SceneUnavailableError: unknown name, or a recording's track file is missing.
    """
    if name not in SCENES:
        raise SceneUnavailableError(f"unknown scene {name!r}; known: {', '.join(SCENES)}")
    try:
        recordings = tuple(read_recording(root, spec) for spec in SCENES[name])
    except SceneUnavailableError as error:
        raise SceneUnavailableError(
            f"scene {name!r} is unavailable under {root}: {error}"
        ) from error
    return Scene(name, recordings)


def available_scenes(root: Path) -> list[str]:
    """Names of the scenes whose track files all exist under ``root``."""
    return [name for name, specs in SCENES.items()
            if all((root / spec.tracks).is_file() for spec in specs)]
