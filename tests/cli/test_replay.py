"""``sfmgnet export-bag``, ``replay --bag`` and ``plot-bag`` against a real service: the round
trip scene → bag → replay → predictions bag equal to the service's own answers for the same
snapshots, read back by the mcap reader; and every unusable input a one-line error."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clients.http_client import SFMGNetClient
from clients.replay import recording_frames
from clients.ros.markers import NS_GOAL, NS_LABEL, NS_MODES, NS_PATH
from sfmgnet.cli import main
from sfmgnet.cli.replay import default_session_id
from sfmgnet.contract import MAX_MODES
from sfmgnet.data import load_scene
from tests.clients.ros.bags import decoded, people, write_bag
from tests.clients.ros.conftest import bag_server  # noqa: F401 - the fixture
from tests.test_cli import PNG_SIGNATURE

#: Stretches of the two scenes (FIRST:LAST frames): about 40 s each, crowds and groups.
STRETCHES = {"eth": (4600, 5200), "zara01": (3000, 4000)}
MODES = 3


def bag_messages(folder) -> dict[str, list]:
    """Each topic's (receive time [ns], decoded message), read by the mcap reader."""
    topics: dict[str, list] = {}
    for _, topic, log_time, message in decoded(folder):
        topics.setdefault(topic, []).append((log_time, message))
    return topics


def stamp(message) -> int:
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


def service_answers(url: str, frames, session_id: str) -> list:
    """The service's answers to the scene's own snapshots, as the bag carries them (people
    only: ``People`` has no walls), in a session of their own."""
    answers = []
    with SFMGNetClient(url) as client:
        for frame in frames:
            body = {k: v for k, v in frame.snapshot.items() if k != "obstacles"}
            answers.append(client.snapshot(session_id, body | {"modes": MODES}))
        client.delete_session(session_id)
    return answers


@pytest.mark.parametrize("scene", sorted(STRETCHES))
def test_scene_to_bag_to_replay_to_bag_equals_the_service(scene, tmp_path, data_root,
                                                          bag_server):  # noqa: F811
    first, last = STRETCHES[scene]
    assert main(["export-bag", "--scene", scene, "--frames", f"{first}:{last}",
                 "--data-root", str(data_root), str(tmp_path / "in")]) == 0
    assert main(["replay", "--bag", str(tmp_path / "in"), "--topic", "/people", "--url",
                 bag_server.url, "--speed", "0", "--modes", str(MODES), "--write-bag",
                 str(tmp_path / "out"), "--json", str(tmp_path / "summary.json")]) == 0
    frames = recording_frames(load_scene(data_root, scene).recording(), first, last, "map")
    answers = service_answers(bag_server.url, frames, f"reference-{scene}")
    out = bag_messages(tmp_path / "out")
    inputs, markers = out["/people"], out["/sfmgnet/markers"]
    paths: dict[int, list] = {}
    for log_time, path in out["/sfmgnet/paths"]:
        paths.setdefault(log_time, []).append(path)
    # Counts and stamps: every input copied, one MarkerArray per answered snapshot at its
    # stamp, one Path per predicted person.
    stamps = [round(frame.timestamp_s * 1e9) for frame in frames]
    assert [t for t, _ in inputs] == [stamp(m) for _, m in inputs] == stamps
    assert [t for t, _ in markers] == stamps
    assert all(stamp(x) == t for t, m in markers for x in m.markers)
    predicted = [[a for a in answer.agents if a.status == "predicted"] for answer in answers]
    assert [len(paths.get(t, [])) for t in stamps] == [len(p) for p in predicted]
    assert sum(map(len, predicted)) > 100
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["answered"] == len(frames) and summary["refused"] == 0
    # The paths and every marker's geometry: the service's answers to 1e-9 m.
    deviations = []
    for t, agents, (_, array) in zip(stamps, predicted, markers, strict=True):
        shown = {(m.ns, m.id): m for m in array.markers if m.action == 0}
        number = {m.text: m.id for (ns, _), m in shown.items() if ns == NS_LABEL}
        for agent, path in zip(agents, paths.get(t, []), strict=True):
            expected = np.array(agent.trajectory)
            deviations.append(np.abs(expected - [[p.pose.position.x, p.pose.position.y]
                                                 for p in path.poses]).max())
            line = shown[(NS_PATH, number[agent.id])].points[1:]
            deviations.append(np.abs(expected - [[p.x, p.y] for p in line]).max())
            for m, mode in enumerate(agent.modes):
                drawn = shown[(NS_MODES, number[agent.id] * MAX_MODES + m)]
                deviations.append(np.abs(np.array(mode.trajectory)
                                         - [[p.x, p.y] for p in drawn.points[1:]]).max())
                assert drawn.color.a == pytest.approx(mode.probability, abs=1e-6)  # float32
            goal = shown[(NS_GOAL, number[agent.id])].pose.position
            deviations.append(np.abs(np.array(agent.goal.position) - [goal.x, goal.y]).max())
    assert max(deviations) <= 1e-9


def test_every_unusable_bag_is_one_line_naming_the_flag(tmp_path, capsys,
                                                        bag_server):  # noqa: F811
    bag = write_bag(tmp_path / "in", {"/people": ("people_msgs/msg/People",
                                                  [(1.0, people(1.0, [("a", 0.0, 0.0)]))])})
    (tmp_path / "taken").mkdir()
    cases = [
        (["--bag", str(tmp_path / "none"), "--topic", "/people"], "--bag: no such file"),
        (["--bag", str(bag), "--topic", "/tracks"],
         "--topic: no topic /tracks in .*; it has /people \\(people_msgs/msg/People\\)"),
        (["--bag", str(bag)], "--topic: required with --bag"),
        (["--scene", "eth", "--topic", "/people"], "--topic: only with --bag"),
        (["--bag", str(bag), "--topic", "/people", "--write-bag", str(tmp_path / "taken")],
         "--write-bag: .*taken exists already"),
        (["--bag", str(bag), "--topic", "/people", "--url", "http://127.0.0.1:9"],
         "--url: http://127.0.0.1:9: .*"),
        (["--bag", str(bag), "--topic", "/people", "--session-id", "robot/1"],
         "--session-id: 'robot/1' is a URL path segment"),
        (["--bag", str(bag), "--topic", "/people", "--session-id", "r" * 70],  # the service's
         "--session-id: String should match pattern"),
    ]
    for flags, message in cases:
        assert main(["replay", *flags, "--url", bag_server.url] if "--url" not in flags
                    else ["replay", *flags]) == 1
        error = capsys.readouterr().err
        assert error.count("\n") == 1, error
        assert re.search("sfmgnet replay: error: " + message, error), error


def test_the_default_session_id_is_a_valid_one_whatever_the_bag_is_called():
    session_id = default_session_id(Path("/data/run #3 (lab)?" + "x" * 80 + ".mcap"))
    assert re.fullmatch(r"replay-[A-Za-z0-9._~-]{40}-[0-9]+", session_id), session_id


def test_a_bad_bag_is_no_traceback_in_a_real_process(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"\x89MCAP0\r\n but not really")
    done = subprocess.run([sys.executable, "-m", "sfmgnet.cli", "replay", "--bag",
                           str(tmp_path / "x.mcap"), "--topic", "/people"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1
    assert done.stderr.startswith("sfmgnet replay: error: --bag: ")
    assert "Traceback" not in done.stderr


def test_export_bag_refuses_an_existing_folder(tmp_path, data_root, capsys):
    (tmp_path / "out").mkdir()
    assert main(["export-bag", "--scene", "eth", "--frames", "4600:4700", "--data-root",
                 str(data_root), str(tmp_path / "out")]) == 1
    assert "sfmgnet export-bag: error: OUT: " in capsys.readouterr().err


def test_plot_bag_draws_a_predictions_bag(tmp_path, data_root, bag_server):  # noqa: F811
    assert main(["export-bag", "--scene", "eth", "--frames", "4600:4800", "--data-root",
                 str(data_root), str(tmp_path / "in")]) == 0
    assert main(["replay", "--bag", str(tmp_path / "in"), "--topic", "/people", "--url",
                 bag_server.url, "--speed", "0", "--write-bag", str(tmp_path / "out")]) == 0
    assert main(["plot-bag", str(tmp_path / "out"), "--out", str(tmp_path / "bag.png")]) == 0
    assert (tmp_path / "bag.png").read_bytes().startswith(PNG_SIGNATURE)


def test_without_the_ros_extra_the_bag_commands_say_so(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rosbags", None)  # import rosbags: ImportError
    for command in (["export-bag", str(tmp_path / "out")],
                    ["replay", "--bag", str(tmp_path), "--topic", "/people"],
                    ["plot-bag", str(tmp_path)]):
        assert main(command) == 1
        assert "need the 'ros' extra: pip install 'sfmgnet[ros]'" in capsys.readouterr().err
