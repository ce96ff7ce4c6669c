"""Bags replayed into a real service (``sfmgnet serve`` on free ports): HTTP against gRPC, and
the documented behaviour for out-of-order stamps, a person who vanishes and returns, a damaged
message, a refused snapshot and a message with nobody in it."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin

from clients.ros.bag_in import InputBag
from clients.ros.markers import DELETE, NS_PATH
from clients.ros.replay import replay_bag, run_bag_replay
from clients.ros.sessions import open_session
from clients.ros.types import PEOPLE, POSE_ARRAY, TRACKED_PERSONS, typestore
from tests.clients.ros.bags import (
    decoded,
    people,
    pose_array,
    tracked_persons,
    walkers,
    write_bag,
)


def replayed(path, server, session_id, grpc=False, speed=0.0, modes=1, write_bag=None):
    answers = []
    result = run_bag_replay(path, "/people", session_id, url=server.url,
                            grpc_target=server.grpc_target if grpc else None, speed=speed,
                            modes=modes, write_bag=write_bag,
                            on_answer=lambda seen, answer: answers.append((seen, answer)))
    return result, answers


def raw(bag_folder, topic):
    """(receive time, bytes) of every message on ``topic``, read by the mcap reader."""
    [path] = bag_folder.glob("*.mcap")
    with path.open("rb") as stream:
        return [(message.log_time, message.data) for _, _, message
                in make_reader(stream).iter_messages(topics=[topic])]


def walking_bag(path, steps=12, stamps=None, frame_ids=None, absent=None):
    """Three walkers at 0.4 s; ``absent``: {name: steps they are not seen at}."""
    messages = []
    for k, persons in enumerate(walkers(3, steps)):
        gone = {name for name, out in (absent or {}).items() if k in out}
        stamp = stamps[k] if stamps else 0.4 * k
        messages.append((0.4 * k, people(stamp, [p for p in persons if p[0] not in gone],
                                         frame_id=frame_ids[k] if frame_ids else "map")))
    return write_bag(path, {"/people": (PEOPLE, messages)})


def test_http_and_grpc_answer_the_same_bag_alike(tmp_path, bag_server):
    path = walking_bag(tmp_path / "in")
    over_http, http_answers = replayed(path, bag_server, "same-http", modes=3)
    over_grpc, grpc_answers = replayed(path, bag_server, "same-grpc", grpc=True, modes=3)
    assert len(http_answers) == len(grpc_answers) == 12
    assert over_http.predicted_people == over_grpc.predicted_people > 0
    for (_, a), (_, b) in zip(http_answers, grpc_answers, strict=True):
        assert a.model_dump(exclude={"session_id"}) == b.model_dump(exclude={"session_id"})


def test_out_of_order_and_repeated_stamps_are_skipped_and_counted(tmp_path, bag_server):
    stamps = [0.0, 0.4, 0.8, 0.6, 1.2, 1.2, 1.6, 2.0, 2.4, 2.8, 3.2, 3.6]
    path = walking_bag(tmp_path / "in", stamps=stamps)
    result, answers = replayed(path, bag_server, "stale")
    assert result.messages == 12 and len(answers) == 10
    assert [(s.index, s.reason) for s in result.stale] == [
        (3, "header stamp 0.600000000 s is not after the last answered 0.800000000 s"),
        (5, "header stamp 1.200000000 s is not after the last answered 1.200000000 s")]
    assert [seen.timestamp_s for seen, _ in answers][:4] == [0.0, 0.4, 0.8, 1.2]
    assert not result.refused  # nothing stale reached the service


def test_a_person_who_vanishes_and_returns(tmp_path, bag_server):
    # p0 is unseen for 3 messages (1.2 s, under the session's 2 s forget_after_s) and comes
    # back predicted at once; p1 is unseen for 6 (2.4 s) and comes back warming up.
    path = walking_bag(tmp_path / "in", steps=16, absent={"p0": range(6, 9),
                                                         "p1": range(6, 12)})
    result, answers = replayed(path, bag_server, "vanish", write_bag=tmp_path / "out")
    assert len(answers) == 16 and not result.refused
    status = [{a.id: a.status for a in answer.agents} for _, answer in answers]
    assert status[5] == {"p0": "predicted", "p1": "predicted", "p2": "predicted"}
    assert "p0" not in status[6] and "p1" not in status[6]
    assert status[9]["p0"] == "predicted"  # back within forget_after_s: its track goes on
    assert status[12]["p1"] == "warming_up"  # back after it: a new track
    markers = [m[3] for m in decoded(tmp_path / "out") if m[1] == "/sfmgnet/markers"]
    numbers = {m.text: m.id for m in markers[5].markers if m.ns == "sfmgnet/label"}
    gone = {(m.ns, m.id) for m in markers[6].markers if m.action == DELETE}
    assert (NS_PATH, numbers["p0"]) in gone and (NS_PATH, numbers["p1"]) in gone
    back = {m.text: m.id for m in markers[9].markers if m.ns == "sfmgnet/label"}
    assert back["p0"] == numbers["p0"]  # the same marker id as before


def test_a_damaged_message_is_skipped_and_still_copied(tmp_path, bag_server):
    messages = [(0.4 * k, people(0.4 * k, persons)) for k, persons in enumerate(walkers(2, 6))]
    damaged = bytes(typestore().serialize_cdr(messages[3][1], PEOPLE))[:30]
    messages[3] = (1.2, damaged)
    path = write_bag(tmp_path / "in", {"/people": (PEOPLE, messages)})
    result, answers = replayed(path, bag_server, "damaged", write_bag=tmp_path / "out")
    assert len(answers) == 5
    assert [s.index for s in result.undecodable] == [3]
    assert "not a valid people_msgs/msg/People" in result.undecodable[0].reason
    assert raw(tmp_path / "out", "/people") == raw(tmp_path / "in", "/people")  # as it was
    assert result.written == {"/people": 6, "/sfmgnet/markers": 5,
                              "/sfmgnet/paths": result.predicted_people}


@pytest.mark.parametrize("grpc", [False, True])
def test_a_refused_snapshot_is_counted_and_the_replay_goes_on(tmp_path, bag_server, grpc):
    frames = ["map"] * 6 + ["odom"] + ["map"] * 5  # one message in another frame
    path = walking_bag(tmp_path / "in", frame_ids=frames)
    result, answers = replayed(path, bag_server, f"refused-{grpc}", grpc=grpc)
    assert [s.index for s in result.refused] == [6]
    assert "frame_id 'odom': this session is in frame 'map'" in result.refused[0].reason
    assert len(answers) == 11 and answers[-1][1].agents[0].status == "predicted"


def test_nobody_in_a_message_clears_the_markers(tmp_path, bag_server):
    messages = [(0.4 * k, people(0.4 * k, persons)) for k, persons in enumerate(walkers(2, 5))]
    messages.append((2.0, people(2.0, [])))
    path = write_bag(tmp_path / "in", {"/people": (PEOPLE, messages)})
    result, _ = replayed(path, bag_server, "nobody", write_bag=tmp_path / "out")
    assert result.empty == 1
    markers = [m[3] for m in decoded(tmp_path / "out") if m[1] == "/sfmgnet/markers"]
    assert len(markers) == 6
    shown = {(m.ns, m.id) for m in markers[4].markers if m.action != DELETE}
    assert shown and {(m.ns, m.id) for m in markers[5].markers} == shown
    assert all(m.action == DELETE for m in markers[5].markers)


def test_real_time_follows_the_bag_clock(tmp_path, bag_server):
    messages = [(0.1 * k, people(0.1 * k, persons)) for k, persons in enumerate(
        walkers(2, 8, dt_s=0.1))]
    path = write_bag(tmp_path / "in", {"/people": (PEOPLE, messages)})
    with InputBag(path, "/people") as bag, open_session("clock", bag_server.url) as session:
        result = replay_bag(bag, session, speed=1.0)
    np.testing.assert_allclose(np.diff(result.due_s), 0.1, atol=1e-9)
    assert result.seconds >= 0.7  # 8 messages 0.1 s apart: never sooner
    assert len(result.answered) == 8 and len(result.slack_s()) == 7


@pytest.mark.parametrize(("typename", "storage"), [
    (PEOPLE, StoragePlugin.SQLITE3), (TRACKED_PERSONS, StoragePlugin.MCAP),
    (POSE_ARRAY, StoragePlugin.MCAP)])
def test_each_input_type_and_storage_end_to_end(tmp_path, bag_server, typename, storage):
    steps = walkers(2, 6)
    make = {PEOPLE: lambda k, persons: people(0.4 * k, persons, frame_id="odom"),
            TRACKED_PERSONS: lambda k, persons: tracked_persons(
                0.4 * k, [(int(name[1:]), x, y, False) for name, x, y in persons]),
            POSE_ARRAY: lambda k, persons: pose_array(
                0.4 * k, [(x, y) for _, x, y in persons], frame_id="odom")}[typename]
    messages = [(0.4 * k, make(k, persons)) for k, persons in enumerate(steps)]
    path = write_bag(tmp_path / "in", {"/tracked": (typename, messages),
                                        "/tf_like": (POSE_ARRAY, [(0.1, pose_array(0.1, []))])},
                     storage)
    answers = []
    result = run_bag_replay(path, "/tracked", f"types-{typename.rpartition('/')[2]}",
                            url=bag_server.url, speed=0,
                            write_bag=tmp_path / "out",
                            on_answer=lambda seen, answer: answers.append(answer))
    assert len(answers) == 6 and answers[-1].frame_id == "odom"
    assert [a.status for a in answers[-1].agents] == ["predicted", "predicted"]
    assert result.written == {"/tracked": 6, "/tf_like": 1, "/sfmgnet/markers": 6,
                              "/sfmgnet/paths": result.predicted_people}
    copied = {topic: schema for schema, topic, _, _ in decoded(tmp_path / "out")}
    assert copied["/tracked"] == typename and copied["/tf_like"] == POSE_ARRAY
