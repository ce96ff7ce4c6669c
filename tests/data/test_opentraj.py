"""OpenTraj readers: the real scenes, and broken files that must warn and go on."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from sfmgnet.data import SceneUnavailableError, available_scenes, load_scene
from sfmgnet.data.opentraj import wall_crossing_share
from sfmgnet.data.opentraj_files import read_destinations, read_groups, read_map, read_tracks

OBSMAT_ROW = "{frame} {pid} {x} 0 {y} 0 0 0\n"


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_real_scenes_load_with_their_facts(data_root):
    assert available_scenes(data_root) == ["eth", "zara01", "univ"]
    eth = load_scene(data_root, "eth").recording()
    assert eth.tracks.frame_stride == 6 and len(np.unique(eth.tracks.agent_id)) == 360
    assert eth.segments.shape == (4, 2, 2) and len(eth.groups) > 50
    assert eth.homography is not None and eth.reference_image is not None
    # The (-20, 5.9) exit lies 12.5 m left of every track: clipped onto the 5 m margin.
    assert eth.destinations[:, 0].min() == pytest.approx(eth.tracks.position[:, 0].min() - 5)
    zara = load_scene(data_root, "zara01").recording()
    assert zara.tracks.frame_stride == 10
    # map.xml is in zara02's frame: replaced by static.txt through H.txt; no destinations.
    assert len(zara.segments) == 33 and len(zara.destinations) == 0
    assert any("another frame" in note for note in zara.notes)
    assert wall_crossing_share(zara.tracks, zara.segments) < 0.001
    univ = load_scene(data_root, "univ")
    assert [r.name for r in univ.recordings] == ["students01", "students03"]
    assert len(univ.recordings[0].groups) == 0 and len(univ.recordings[1].groups) > 90


def test_missing_scenes_are_unavailable_not_a_crash(data_root, tmp_path):
    for name in ("hotel", "zara02"):
        with pytest.raises(SceneUnavailableError, match=name):
            load_scene(data_root, name)
    with pytest.raises(SceneUnavailableError, match="unknown scene"):
        load_scene(data_root, "atlantis")
    assert available_scenes(tmp_path) == []


def test_a_scene_in_the_same_layout_works_under_another_name(data_root, tmp_path):
    """hotel and zara02 are not in our copy; the same layout under their paths must read."""
    shutil.copytree(data_root / "ETH" / "seq_eth", tmp_path / "ETH" / "seq_hotel")
    shutil.copytree(data_root / "UCY" / "zara01", tmp_path / "UCY" / "zara02")
    assert available_scenes(tmp_path) == ["hotel", "zara02"]
    hotel = load_scene(tmp_path, "hotel").recording()
    assert hotel.name == "seq_hotel" and len(hotel.segments) == 4
    # zara02's own map is taken to be in its tracks' frame. Here the files are zara01's, whose
    # map lies off its tracks without crossing them: the automatic crossing check cannot tell,
    # which is why zara01's mismatch is a recorded fact of that scene rather than a guess.
    zara02 = load_scene(tmp_path, "zara02").recording()
    assert zara02.tracks.frame_stride == 10 and len(zara02.segments) == 7


def test_broken_track_file_warns_and_keeps_the_good_rows(tmp_path, caplog):
    path = write(tmp_path / "obsmat.txt",
                 OBSMAT_ROW.format(frame=0, pid=1, x=0.0, y=0.0)
                 + "\n"
                 + "1 2 3\n"
                 + OBSMAT_ROW.format(frame=10, pid=1, x="nan", y=0.0)
                 + "ten 1 0 0 0 0 0 0\n"
                 + OBSMAT_ROW.format(frame=10, pid=1, x=0.4, y=0.0)
                 + OBSMAT_ROW.format(frame=10, pid=1, x=9.0, y=9.0)
                 + OBSMAT_ROW.format(frame=20, pid=1, x=0.8, y="inf"))
    with caplog.at_level(logging.WARNING):
        tracks, notes = read_tracks(path)
    assert tracks.frame.tolist() == [0, 10]
    np.testing.assert_array_equal(tracks.position, [[0.0, 0.0], [0.4, 0.0]])
    assert tracks.frame_stride == 10
    text = caplog.text
    for quirk in ("blank line", "ragged row", "non-finite value", "non-numeric row",
                  "duplicate (frame, id)"):
        assert quirk in text, quirk
    assert len(notes) == 5


def test_empty_track_file_gives_empty_tracks(tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        tracks, _ = read_tracks(write(tmp_path / "obsmat.txt", ""))
    assert len(tracks) == 0 and "no usable rows" in caplog.text


def test_groups_quirks(tmp_path, caplog):
    path = write(tmp_path / "groups.txt", "4\n\n1 2\n3 3 4\n2 5\n7 8\n9\nx 6 5\n")
    with caplog.at_level(logging.WARNING):
        groups, _ = read_groups(path, known_ids={1, 2, 3, 4, 5, 6, 7})
    assert groups == ((1, 2), (3, 4), (6, 5))
    for quirk in ("first line is a count", "blank line", "id repeated", "already in another",
                  "never seen", "fewer than two", "non-numeric id"):
        assert quirk in caplog.text, quirk


def test_destinations_placeholders_and_clipping(tmp_path):
    tracks, _ = read_tracks(write(tmp_path / "obsmat.txt",
                                  OBSMAT_ROW.format(frame=0, pid=1, x=0, y=0)
                                  + OBSMAT_ROW.format(frame=10, pid=1, x=4, y=4)))
    path = write(tmp_path / "destinations.txt", "1 1\n1e5 1e5\n-50 2\nbad line\n")
    destinations, notes = read_destinations(path, tracks)
    np.testing.assert_array_equal(destinations, [[1, 1], [-5, 2]])
    assert len(notes) == 3


def test_map_with_circles_bad_elements_and_broken_xml(tmp_path, caplog):
    path = write(tmp_path / "map.xml", """<?xml version="1.0"?>
<Trial xmlns="https://github.com/amiryanj/OpenTraj"><obstacles><obstacle><TrialObstacle>
<Lines><Line x1="0" y1="0" x2="1" y2="0" /><Line x1="2" y1="2" x2="2" y2="2" />
<Line x1="a" y1="0" x2="1" y2="0" /></Lines>
<Circles><Circle x="3" y="4" radius="0.5" /><Circle x="3" y="4" radius="-1" /></Circles>
</TrialObstacle></obstacle></obstacles></Trial>""")
    with caplog.at_level(logging.WARNING):
        segments, circles, _ = read_map(path)
    np.testing.assert_array_equal(segments, [[[0, 0], [1, 0]]])
    np.testing.assert_array_equal(circles, [[3, 4, 0.5]])
    assert "degenerate segment" in caplog.text and "non-positive radius" in caplog.text
    segments, circles, notes = read_map(write(tmp_path / "broken.xml", "<Trial><Line"))
    assert segments.shape == (0, 2, 2) and circles.shape == (0, 3) and "unreadable" in notes[0]


def test_scene_with_missing_optional_files_and_a_misaligned_map(data_root, tmp_path, caplog):
    folder = tmp_path / "ETH" / "seq_eth"
    folder.mkdir(parents=True)
    shutil.copy(data_root / "ETH" / "seq_eth" / "obsmat.txt", folder / "obsmat.txt")
    with caplog.at_level(logging.WARNING):
        recording = load_scene(tmp_path, "eth").recording()
    assert "map ETH/seq_eth/map.xml missing" in caplog.text
    assert recording.segments.shape == (0, 2, 2) and recording.groups == ()
    # A wall right through the walkway is crossed by many steps: the map is refused.
    write(folder / "map.xml", '<Trial><Line x1="-10" y1="5" x2="20" y2="5" /></Trial>')
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        recording = load_scene(tmp_path, "eth").recording()
    assert recording.segments.shape == (0, 2, 2)
    assert "cross an obstacle segment" in caplog.text
