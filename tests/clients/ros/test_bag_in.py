"""Reading bags for a replay: each input type decoded from a real bag in both storages (ids,
positions, groups, frames, stamps), and every way a bag can be unusable refused with a message
that names the parameter and the reason."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from clients.ros.bag_in import InputBag
from clients.ros.messages import serialize
from clients.ros.people import snapshot_body
from clients.ros.types import PEOPLE, POSE_ARRAY, TRACKED_PERSONS, BagError, typestore
from tests.clients.ros.bags import ns, people, pose_array, tracked_persons, write_bag


def observations(path, topic):
    with InputBag(path, topic) as bag:
        return [bag.decode(m) for m in bag.messages() if bag.is_replayed(m)]


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_people_ids_positions_groups_and_stamps_from_both_storages(tmp_path, storage):
    messages = [(10.0 + k, people(100.0 + 0.4 * k, [("7", 1.5 + k, -2.25), ("9", 3.0, 4.0 + k),
                                                    ("11", 0.0, 0.0)],
                                  frame_id="eth_world", groups={"7": "a", "11": "a", "9": "b"}))
                for k in range(3)]
    path = write_bag(tmp_path / "bag", {"/people": (PEOPLE, messages),
                                         "/other": (POSE_ARRAY, [(10.5, pose_array(1.0, []))])},
                     storage)
    seen = observations(path, "/people")
    assert [s.stamp_ns for s in seen] == [ns(100.0), ns(100.4), ns(100.8)]
    assert seen[1].timestamp_s == 100.4  # the nearest float, as a client would write it
    assert seen[2].ids == ["7", "9", "11"]
    np.testing.assert_array_equal(seen[2].positions, [[3.5, -2.25], [3.0, 6.0], [0.0, 0.0]])
    assert seen[0].groups == [["7", "11"]]  # "b" has one member: no group
    assert seen[0].frame_id == "eth_world"
    body = snapshot_body(seen[0], modes=3)
    assert body == {"timestamp": 100.0, "frame_id": "eth_world", "groups": [["7", "11"]],
                    "modes": 3, "agents": [{"id": "7", "position": [1.5, -2.25]},
                                           {"id": "9", "position": [3.0, 4.0]},
                                           {"id": "11", "position": [0.0, 0.0]}]}


def test_tracked_persons_by_track_id_leaving_occluded_tracks_out(tmp_path):
    path = write_bag(tmp_path / "bag", {"/spencer/perception/tracked_persons": (
        TRACKED_PERSONS, [(1.0, tracked_persons(5.0, [(42, 1.0, 2.0, False),
                                                      (43, 9.0, 9.0, True),
                                                      (44, -1.0, 0.5, False)]))])})
    [seen] = observations(path, "/spencer/perception/tracked_persons")
    assert seen.ids == ["42", "44"]
    np.testing.assert_array_equal(seen.positions, [[1.0, 2.0], [-1.0, 0.5]])
    assert seen.frame_id == "odom" and seen.groups == []


def test_pose_array_ids_by_order_and_an_unset_stamp_takes_the_bag_time(tmp_path):
    path = write_bag(tmp_path / "bag", {"/poses": (POSE_ARRAY, [
        (7.25, pose_array(0.0, [(1.0, 1.0), (2.0, 2.0)]))])})
    [seen] = observations(path, "/poses")
    assert seen.ids == ["0", "1"]
    assert seen.stamp_ns == ns(7.25)  # header stamp 0 means unset


def test_a_bare_mcap_file_reads_like_its_bag_folder(tmp_path):
    path = write_bag(tmp_path / "bag", {"/people": (PEOPLE, [(1.0, people(1.0, [("a", 0, 0)]))])})
    [mcap] = path.glob("*.mcap")
    assert observations(mcap, "/people")[0].ids == ["a"]


def test_a_person_without_a_name_makes_the_message_undecodable(tmp_path):
    path = write_bag(tmp_path / "bag", {"/people": (PEOPLE, [(1.0, people(1.0, [("", 0, 0)]))])})
    with InputBag(path, "/people") as bag, pytest.raises(ValueError, match=r"people\[0\] has no"):
        bag.decode(next(bag.messages()))


def test_bytes_that_are_not_the_type_are_a_value_error_not_a_traceback(tmp_path):
    good = serialize(people(1.0, [("a", 1.0, 2.0)]))
    path = write_bag(tmp_path / "bag", {"/people": (PEOPLE, [(1.0, good[:20]),
                                                              (2.0, b"\x00\x01\x00\x00junk")])})
    with InputBag(path, "/people") as bag:
        for message in bag.messages():
            with pytest.raises(ValueError, match="not a valid people_msgs/msg/People"):
                bag.decode(message)


@pytest.mark.parametrize(("make", "match"), [
    (lambda p: p / "nothing", "bag: no such file or folder"),
    (lambda p: (p / "empty").mkdir() or p / "empty", "bag: .* is not a ROS 2 bag"),
    (lambda p: (p / "x.mcap").write_text("not a bag") and p / "x.mcap",
     "bag: .* cannot be read as a ROS 2 bag: File magic is invalid"),
    (lambda p: (p / "x.db3").write_text("not a bag") and p / "x.db3",
     "bag: .* cannot be read as a ROS 2 bag: .*not a database"),
])
def test_what_is_not_a_bag(tmp_path, make, match):
    with pytest.raises(BagError, match=match):
        InputBag(make(tmp_path), "/people")


def test_a_missing_topic_names_the_topics_there_are(tmp_path):
    path = write_bag(tmp_path / "bag", {"/people": (PEOPLE, [(1.0, people(1.0, [("a", 0, 0)]))]),
                                         "/poses": (POSE_ARRAY, [(1.0, pose_array(1.0, []))])})
    with pytest.raises(BagError, match=r"topic: no topic /tracks in .*; it has /people "
                                       r"\(people_msgs/msg/People\), /poses"):
        InputBag(path, "/tracks")


def test_an_unknown_type_names_the_types_replay_reads(tmp_path):
    string = typestore().types["std_msgs/msg/String"](data="hi")
    path = write_bag(tmp_path / "bag", {"/people": ("std_msgs/msg/String", [(1.0, string)])})
    with pytest.raises(BagError, match=r"topic: /people is std_msgs/msg/String, not one of .*"
                                       r"people_msgs/msg/People, spencer_tracking_msgs"):
        InputBag(path, "/people")


def bag_with_definition(path, definition: str):
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/people", PEOPLE, msgdef=definition,
                                           rihs01="RIHS01_" + "0" * 64)
        writer.write(connection, 1, serialize(people(1.0, [("a", 0, 0)])))
    return path


def test_a_malformed_definition_in_the_bag_is_refused(tmp_path):
    path = bag_with_definition(tmp_path / "bag", "std_msgs/Header header\npeople_msgs/Person[ "
                                                 "people\n")
    with pytest.raises(BagError, match="topic /people: the bag's definition of "
                                       "people_msgs/msg/People is malformed"):
        InputBag(path, "/people")


def test_a_different_definition_under_the_same_name_is_refused(tmp_path):
    # A fork's Person with one more field: its bytes would not decode as ours.
    definition = typestore().generate_msgdef(PEOPLE, ros_version=2)[0].replace(
        "string[] tags\n", "string[] tags\nfloat64 height\n")
    path = bag_with_definition(tmp_path / "bag", definition)
    with pytest.raises(BagError, match=r"the bag defines people_msgs/msg/Person with fields "
                                       r"\[.*'height'\], this package with"):
        InputBag(path, "/people")
