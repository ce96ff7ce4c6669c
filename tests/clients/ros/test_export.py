"""A real scene written as a bag, read back by an independent reader (mcap with its ROS 2
decoder, which decodes from the schema the file carries, as Foxglove does)."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin

from clients.replay import recording_frames
from clients.ros.bag_in import InputBag
from clients.ros.export import export_bag, resampled_frames
from clients.ros.types import BagError
from sfmgnet.data import load_scene
from sfmgnet.data.base import Recording, Tracks
from tests.clients.ros.bags import decoded


@pytest.fixture(scope="module")
def eth(data_root):
    return load_scene(data_root, "eth").recording()


def test_every_annotated_frame_as_one_people_message(eth, tmp_path):
    frames = recording_frames(eth, 4600, 4800, frame_id="map")
    assert export_bag(frames, tmp_path / "eth") == len(frames)
    messages = decoded(tmp_path / "eth")
    assert len(messages) == len(frames)
    rows = eth.tracks.frame
    for frame, (schema, topic, log_time, people) in zip(frames, messages, strict=True):
        assert (schema, topic) == ("people_msgs/msg/People", "/people")
        stamp = people.header.stamp.sec * 10**9 + people.header.stamp.nanosec
        # The frame's time to the microsecond, as `replay --scene` sends it.
        assert stamp == log_time == round(frame.frame * 0.4 / 6, 6) * 10**9
        assert people.header.frame_id == "map"
        annotated = np.flatnonzero(rows == frame.frame)
        assert [p.name for p in people.people] == [str(i) for i in eth.tracks.agent_id[annotated]]
        np.testing.assert_array_equal([[p.position.x, p.position.y] for p in people.people],
                                      eth.tracks.position[annotated])
        tags = {}
        for person in people.people:
            assert person.reliability == 1.0
            tags.update({person.name: dict(zip(person.tagnames, person.tags, strict=True))})
        groups = {}
        for name, tag in tags.items():
            if "group" in tag:
                groups.setdefault(tag["group"], []).append(name)
        assert sorted(map(sorted, groups.values())) == sorted(map(sorted,
                                                                  frame.snapshot["groups"]))
    assert any(frame.snapshot["groups"] for frame in frames)  # the tags were exercised


def test_velocity_is_the_backward_difference(eth, tmp_path):
    frames = recording_frames(eth, 4600, 4700, frame_id="map")
    export_bag(frames, tmp_path / "eth")
    first, second = decoded(tmp_path / "eth")[:2]
    before = {p.name: p for p in first[3].people}
    for person in second[3].people:
        if person.name in before:
            previous = before[person.name].position
            assert person.velocity.x == pytest.approx((person.position.x - previous.x) / 0.4)
            assert person.velocity.y == pytest.approx((person.position.y - previous.y) / 0.4)


def test_resampled_to_10_hz_interpolates_between_annotations(eth):
    frames = resampled_frames(eth, 10.0)
    steps = np.diff([f.timestamp_s for f in frames]) / 0.1
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)  # on the grid (nobody: none)
    assert np.median(steps) == pytest.approx(1.0)
    by_time = {round(f.timestamp_s * 1e9): {a["id"]: a["position"] for a in f.snapshot["agents"]}
               for f in frames}
    annotated = recording_frames(eth, frame_id="map")
    a, b = annotated[100], annotated[101]
    common = {x["id"]: x["position"] for x in a.snapshot["agents"]}
    after = {x["id"]: x["position"] for x in b.snapshot["agents"]}
    middle = by_time[round((a.timestamp_s + 0.2) * 1e9)]
    shared = set(common) & set(after)
    assert shared
    for agent_id in shared:
        np.testing.assert_allclose(middle[agent_id], np.mean([common[agent_id],
                                                              after[agent_id]], axis=0))
        np.testing.assert_allclose(by_time[round(a.timestamp_s * 1e9)][agent_id],
                                   common[agent_id])


def test_a_track_is_not_bridged_across_a_long_gap():
    # Person 1 at frames 0, 10, then 40, 50 (stride 10 = 0.4 s): a 1.2 s gap; person 2 always.
    frames = np.array([0, 10, 40, 50, 0, 10, 20, 30, 40, 50])
    agents = np.array([1, 1, 1, 1, 2, 2, 2, 2, 2, 2])
    positions = np.column_stack([np.arange(10.0), np.zeros(10)])
    recording = Recording("gap", Tracks(frames, agents, positions, frame_stride=10, step_s=0.4))
    present = {round(f.timestamp_s, 3): {a["id"] for a in f.snapshot["agents"]}
               for f in resampled_frames(recording, 10.0)}
    assert present[0.2] == present[1.8] == {"1", "2"}  # within one step: interpolated
    assert present[0.4] == present[1.6] == {"1", "2"}  # annotated
    assert present[0.5] == present[1.0] == present[1.5] == {"2"}  # in the gap: absent


def test_sqlite3_storage_and_the_output_is_never_overwritten(eth, tmp_path):
    frames = recording_frames(eth, 4600, 4640, frame_id="map")
    export_bag(frames, tmp_path / "eth", storage=StoragePlugin.SQLITE3)
    with InputBag(tmp_path / "eth", "/people") as bag:
        assert bag.message_count == len(frames)
    with pytest.raises(BagError, match=r"out: .* exists already"):
        export_bag(frames, tmp_path / "eth")
