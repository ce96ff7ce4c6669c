"""ROS 2 bags against `make run`'s service (``sfmgnet serve --model models/sfmgnet.onnx`` on a
free loopback port, HTTP):

1. the round trip on whole scenes: eth and zara01 exported as bags of people_msgs/People at
   their annotation rate, replayed as fast as the service answers with the predictions bag
   written, its Paths against the service's answers to the scene's own snapshots in a session
   of their own (max deviation [m], message counts);
2. a 10 Hz bag (eth, every track interpolated to 0.1 s) replayed at real time with the
   predictions bag written: lateness of each answer after its message was due, slack before
   the next message was due (p1: the slack 99 % of messages had at least), and what writing
   the bag cost as a share of the replay; then the same bag as fast as the service answers
   (the write share when nothing waits); each with one future per person (the replay's
   default) and with three (``--modes 3``: the markers' other futures).

Run: .venv/bin/python benchmarks/bench_ros_replay.py [--seconds 60] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from bench_service import start_server
from rosbags.rosbag2 import Reader

from clients.http_client import SFMGNetClient
from clients.replay import recording_frames
from clients.ros.bag_out import PATHS_TOPIC, OutputBag
from clients.ros.export import export_bag, resampled_frames
from clients.ros.replay import run_bag_replay
from clients.ros.types import PATH, typestore
from sfmgnet.data import load_scene, resolve_data_root

#: Futures per person in the round trips (the markers' other futures exercised).
ROUND_TRIP_MODES = 3


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bag_paths(folder: Path) -> dict[int, list[np.ndarray]]:
    """The predictions bag's Paths by receive time [ns]: (12, 2) positions [m] each."""
    paths: dict[int, list[np.ndarray]] = {}
    with Reader(folder) as reader:
        for connection, log_time, raw in reader.messages():
            if connection.topic == PATHS_TOPIC:
                message = typestore().deserialize_cdr(raw, PATH)
                paths.setdefault(log_time, []).append(np.array(
                    [[p.pose.position.x, p.pose.position.y] for p in message.poses]))
    return paths


def round_trip(url: str, root: Path, scene: str, folder: Path) -> dict[str, Any]:
    frames = recording_frames(load_scene(root, scene).recording(), frame_id="map")
    export_bag(frames, folder / scene)
    result = run_bag_replay(folder / scene, "/people", f"bench-{scene}", url=url, speed=0,
                            modes=ROUND_TRIP_MODES, write_bag=folder / f"{scene}-out")
    paths, worst, compared = bag_paths(folder / f"{scene}-out"), 0.0, 0
    with SFMGNetClient(url, timeout_s=30) as client:
        for frame in frames:
            body = {k: v for k, v in frame.snapshot.items() if k != "obstacles"}
            answer = client.snapshot(f"reference-{scene}", body | {"modes": ROUND_TRIP_MODES})
            predicted = [a for a in answer.agents if a.status == "predicted"]
            got = paths.get(round(frame.timestamp_s * 1e9), [])
            if len(got) != len(predicted):
                raise AssertionError(f"{scene} at {frame.timestamp_s}: {len(got)} paths, "
                                     f"{len(predicted)} predicted")
            for agent, path in zip(predicted, got, strict=True):
                worst = max(worst, float(np.abs(np.array(agent.trajectory) - path).max()))
                compared += 1
        client.delete_session(f"reference-{scene}")
    summary = result.summary()
    return {"scene": scene, "messages": summary["messages"], "answered": summary["answered"],
            "written": summary["written"], "paths_compared": compared,
            "max_deviation_m": worst}


def ten_hz(url: str, root: Path, folder: Path, seconds: float, start_s: float
           ) -> dict[str, Any]:
    frames = [f for f in resampled_frames(load_scene(root, "eth").recording(), 10.0)
              if start_s <= f.timestamp_s < start_s + seconds]
    export_bag(frames, folder / "eth10")
    people = [len(f.snapshot["agents"]) for f in frames]
    out: dict[str, Any] = {"messages": len(frames), "people_mean": float(np.mean(people)),
                           "people_max": int(max(people))}
    for modes, name, speed in ((1, "real_time", 1.0), (1, "fastest", 0.0),
                               (3, "real_time", 1.0), (3, "fastest", 0.0)):
        label = f"modes{modes}_{name}"
        answers: list[tuple[Any, Any]] = []
        result = run_bag_replay(folder / "eth10", "/people", f"bench-10hz-{label}", url=url,
                                speed=speed, modes=modes, write_bag=folder / f"eth10-{label}",
                                on_answer=lambda seen, answer, kept=answers: kept.append(
                                    (seen, answer)))
        summary = result.summary()
        out[label] = {key: summary[key] for key in (
            "answered", "refused", "seconds", "write_bag_s", "write_bag_share",
            "lateness_p50_s", "lateness_p99_s", "lateness_max_s", "slack_p1_s",
            "slack_min_s", "behind")}
        if speed == 0:
            out[label]["writing_alone_ms_per_message"] = writing_alone_ms(
                answers, folder / f"alone-{label}")
    return out


def writing_alone_ms(answers: list[tuple[Any, Any]], folder: Path, passes: int = 3) -> float:
    """The recorded answers written again to new predictions bags in ``folder`` with nothing
    else running in this process: the best of ``passes`` [ms per message]."""
    best = float("inf")
    for n in range(passes):
        out = OutputBag(folder / str(n), [], lifetime_s=0.3)
        started = time.perf_counter()
        for seen, answer in answers:
            out.answer(seen, seen.stamp_ns, answer)
        out.close()
        best = min(best, (time.perf_counter() - started) / len(answers) * 1e3)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="of the 10 Hz bag")
    parser.add_argument("--start", type=float, default=300.0,
                        help="where the 10 Hz stretch starts [s of eth]")
    parser.add_argument("--data-root", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    root = resolve_data_root(args.data_root)
    port = free_port()
    server = start_server(["--host", "127.0.0.1", "--model", "models/sfmgnet.onnx"], port)
    url = f"http://127.0.0.1:{port}"
    try:
        with tempfile.TemporaryDirectory() as scratch:
            folder = Path(scratch)
            report = {"cpus": os.cpu_count(), "round_trip_modes": ROUND_TRIP_MODES,
                      "round_trip": [round_trip(url, root, s, folder) for s in ("eth", "zara01")],
                      "ten_hz": ten_hz(url, root, folder, args.seconds, args.start)}
    finally:
        server.terminate()
        server.wait(timeout=30)
    print(json.dumps(report, indent=2))
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
