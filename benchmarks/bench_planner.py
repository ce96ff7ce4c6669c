"""What a planner asks every cycle, over HTTP on loopback: a session snapshot of 20 walkers
and a robot, plain; with 5 modes per person; with the robot's plan; and with 8 candidate
plans for the robot. The four kinds are interleaved request by request, so a busy moment hits
them alike. One server process per graph (``sfmgnet serve``, as bench_service.py starts it).

Run: .venv/bin/python benchmarks/bench_planner.py [--rounds 150] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path
from typing import Any

import httpx
from bench_service import N_AGENTS, start_server, walkers

PERIOD_S = 0.1
KINDS = ("plain", "modes=5", "plans=1", "candidates=8")


def robot_plan(position: list[float], heading_rad: float, speed_mps: float = 1.0) -> list:
    return [[position[0] + speed_mps * 0.4 * k * math.cos(heading_rad),
             position[1] + speed_mps * 0.4 * k * math.sin(heading_rad)] for k in range(1, 13)]


def snapshot(n: int, kind: str) -> dict[str, Any]:
    t = n * PERIOD_S
    robot = [0.3 * t, 0.0]
    body: dict[str, Any] = {"timestamp": t,
                            "agents": [*walkers(t), {"id": "robot", "position": robot}]}
    if kind == "modes=5":
        body["modes"] = 5
    elif kind == "plans=1":
        body["plans"] = [{"id": "robot", "trajectory": robot_plan(robot, 0.0)}]
    elif kind == "candidates=8":
        body["candidates"] = [{"plans": [{"id": "robot", "trajectory": robot_plan(
            robot, 2 * math.pi * c / 8)}]} for c in range(8)]
    return body


def measure(url: str, rounds: int) -> dict[str, dict[str, float]]:
    latencies: dict[str, list[float]] = {kind: [] for kind in KINDS}
    with httpx.Client(base_url=url, timeout=30) as client:
        for n in range(rounds):
            for kind in KINDS:  # each kind its own session, one snapshot per round
                sent = time.perf_counter()
                session = kind.replace("=", "-")  # session ids are URL-safe
                response = client.post(f"/v1/sessions/{session}/snapshots",
                                       json=snapshot(n, kind))
                elapsed = time.perf_counter() - sent
                assert response.status_code == 200, response.text
                if n >= 3:  # warming up: the tracks are new
                    latencies[kind].append(elapsed)
    out = {}
    for kind, values in latencies.items():
        ordered = sorted(values)
        out[kind] = {"requests": len(values), "median_ms": 1e3 * statistics.median(ordered),
                     "p99_ms": 1e3 * ordered[int(0.99 * (len(ordered) - 1))]}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=150)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    results = {}
    for model in ("models/sfmgnet.onnx", "models/sfmgnet-fast.onnx"):
        port = 8766
        server = start_server(["--model", model], port)
        try:
            results[model] = measure(f"http://127.0.0.1:{port}", args.rounds)
        finally:
            server.terminate()
            server.wait(timeout=30)
        print(f"{model} ({N_AGENTS} walkers and a robot):")
        plain = results[model]["plain"]["median_ms"]
        for kind, row in results[model].items():
            print(f"  {kind:13s} median {row['median_ms']:6.2f} ms  p99 {row['p99_ms']:6.2f} ms"
                  f"  ({row['median_ms'] / plain:.2f}x plain)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
