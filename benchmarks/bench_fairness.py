"""One request cannot stall the service: while other clients send the largest requests the
limits accept, back to back, does ``/healthz`` still answer at once, does a planner's 20-agent
snapshot keep its latency, and does the server's memory stay bounded?

A server is started as ``sfmgnet serve`` starts it (one worker, default settings, the
default graph unless ``--model``). For ``--seconds``, at once:

- a prober GETs ``/healthz`` every 50 ms (targets: every answer within 100 ms);
- a planner POSTs 20-agent snapshots of one session at 10/s (target: p99 ≤ 50 ms);
- ``--predict-clients`` clients each POST the maximal ``/v1/predict`` back to back: 512
  agents, 16 destinations, 256 obstacles, modes 9 and 16 candidate plans (13,312 of the
  16,384 agent-futures of the work budget), each history as long as the 4 MiB body allows,
  every agent observed at its own jittered times (the goal estimate's worst case);
- ``--batch-clients`` clients each POST the maximal ``/v1/batch`` back to back: 32 scenes of
  512 agents (the whole work budget), 4 history points each, every fourth agent with its
  future;
- the server's resident memory is sampled every 0.25 s (target: under 1.5 GB).

Run: .venv/bin/python benchmarks/bench_fairness.py [--seconds 60] [--json out.json]
(``make bench-fairness``). Numbers go to docs/benchmarks.md; the tests assert only what must
never happen (tests/service/test_bounded_work.py).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import orjson

from clients.load import rss_mb

AGENTS = 512
BODY_LIMIT_BYTES = 4 * 1024 * 1024


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def walkers(rng: np.random.Generator, n: int, points: int, jitter_s: float
            ) -> list[dict[str, Any]]:
    """``n`` walkers at 1.3 m/s, each observed ``points`` times every 0.1 s ± ``jitter_s``."""
    agents = []
    for a in range(n):
        start = rng.uniform(-40, 40, 2)
        heading = rng.uniform(0, 2 * np.pi)
        velocity = 1.3 * np.array([np.cos(heading), np.sin(heading)])
        times = np.arange(points) * 0.1 + rng.uniform(0, jitter_s, points)
        times = np.maximum.accumulate(times + np.arange(points) * 1e-6)
        history = [[round(float(t), 6), *(start + velocity * t).round(4).tolist()]
                   for t in times]
        agents.append({"id": f"p{a}", "history": history})
    return agents


def maximal_predict(seed: int = 0) -> bytes:
    """The largest /v1/predict the default limits take (see the module docstring)."""
    def body(points: int) -> bytes:
        rng = np.random.default_rng(seed)
        return orjson.dumps(scene_body(rng, walkers(rng, AGENTS, points, jitter_s=0.03)))

    small, large = len(body(8)), len(body(16))
    points = 8 + int((BODY_LIMIT_BYTES * 0.97 - small) / ((large - small) / 8))
    return body(points)


def scene_body(rng: np.random.Generator, agents: list[dict[str, Any]]) -> dict[str, Any]:
    robot = agents[0]
    _, x, y = robot["history"][-1]
    candidates = []
    for c in range(16):
        heading = 2 * np.pi * c / 16
        step = (0.4 * 1.2 * np.array([np.cos(heading), np.sin(heading)])).tolist()
        plan = [[x + step[0] * k, y + step[1] * k] for k in range(1, 13)]
        candidates.append({"plans": [{"id": robot["id"], "trajectory": plan}]})
    segments = [[[float(v) for v in rng.uniform(-50, 50, 2)] for _ in range(2)]
                for _ in range(256)]
    return {"agents": agents, "timestamp": max(a["history"][-1][0] for a in agents),
            "destinations": rng.uniform(-60, 60, (16, 2)).round(2).tolist(),
            "obstacles": {"segments": segments}, "modes": 9, "candidates": candidates}


def maximal_batch(seed: int = 1) -> bytes:
    """The largest /v1/batch the work budget takes: 32 scenes × 512 agents, 4 history points
    each, every fourth agent with its future (the body limit allows no more)."""
    rng = np.random.default_rng(seed)
    scenes = []
    for _ in range(32):
        agents = walkers(rng, AGENTS, 4, jitter_s=0.0)
        future = {a["id"]: [[a["history"][-1][1] + 0.5 * k, a["history"][-1][2]]
                            for k in range(1, 13)] for a in agents[::4]}
        scenes.append({"agents": agents, "future": future})
    body = orjson.dumps({"scenes": scenes})
    assert len(body) <= BODY_LIMIT_BYTES, len(body)
    return body


def planner_snapshot(k: int) -> dict[str, Any]:
    """The planner's k-th snapshot: 20 people walking past each other."""
    t = 0.1 * k
    return {"timestamp": t, "agents": [
        {"id": str(a), "position": [(-1) ** a * (1.2 * t - 5 + 0.3 * a), 0.8 * (a % 10)]}
        for a in range(20)]}


class Recorder:
    def __init__(self) -> None:
        self.latencies_ms: dict[str, list[float]] = {}
        self.statuses: dict[str, dict[int, int]] = {}

    def note(self, name: str, started: float, status: int) -> None:
        self.latencies_ms.setdefault(name, []).append((time.perf_counter() - started) * 1e3)
        counts = self.statuses.setdefault(name, {})
        counts[status] = counts.get(status, 0) + 1

    def summary(self, name: str) -> dict[str, Any]:
        values = sorted(self.latencies_ms.get(name, []))
        if not values:
            return {"requests": 0}
        return {"requests": len(values), "statuses": self.statuses[name],
                "p50_ms": round(statistics.median(values), 1),
                "p99_ms": round(values[min(len(values) - 1, int(0.99 * len(values)))], 1),
                "max_ms": round(values[-1], 1),
                "over_100_ms": sum(v > 100 for v in values),
                "over_50_ms": sum(v > 50 for v in values)}


async def run(url: str, pid: int, seconds: float, predict_clients: int, batch_clients: int
              ) -> dict[str, Any]:
    predict_body, batch_body = maximal_predict(), maximal_batch()
    recorder = Recorder()
    rss: list[tuple[float, float]] = []
    start = time.perf_counter()
    deadline = start + seconds
    headers = {"content-type": "application/json"}

    async def every(period_s: float, call: Any) -> None:
        next_at = time.perf_counter()
        while next_at < deadline:
            await call()
            next_at += period_s
            await asyncio.sleep(max(0.0, next_at - time.perf_counter()))

    async def back_to_back(name: str, path: str, body: bytes) -> None:
        async with httpx.AsyncClient(base_url=url, timeout=600) as http:
            while time.perf_counter() < deadline:
                started = time.perf_counter()
                response = await http.post(path, content=body, headers=headers)
                recorder.note(name, started, response.status_code)

    async with httpx.AsyncClient(base_url=url, timeout=30) as probe, \
            httpx.AsyncClient(base_url=url, timeout=30) as planner:
        async def healthz() -> None:
            started = time.perf_counter()
            recorder.note("healthz", started, (await probe.get("/healthz")).status_code)

        frame = iter(range(10**9))

        async def snapshot() -> None:
            started = time.perf_counter()
            response = await planner.post("/v1/sessions/planner/snapshots",
                                          json=planner_snapshot(next(frame)))
            recorder.note("snapshot", started, response.status_code)

        async def memory() -> None:
            rss.append((round(time.perf_counter() - start, 2), round(rss_mb(pid), 1)))

        heavy = [back_to_back("predict", "/v1/predict", predict_body)
                 for _ in range(predict_clients)]
        heavy += [back_to_back("batch", "/v1/batch", batch_body) for _ in range(batch_clients)]
        await asyncio.sleep(0)
        await asyncio.gather(every(0.05, healthz), every(0.1, snapshot), every(0.25, memory),
                             *heavy)
    return {"seconds": seconds, "predict_body_mb": round(len(predict_body) / 2**20, 2),
            "batch_body_mb": round(len(batch_body) / 2**20, 2),
            **{name: recorder.summary(name) for name in ("healthz", "snapshot", "predict",
                                                         "batch")},
            "rss_mb_max": max(mb for _, mb in rss), "rss_mb_start": rss[0][1],
            "rss_mb": rss[::8]}


def start_server(args: list[str], settings: dict[str, str] | None = None
                 ) -> tuple[subprocess.Popen, str, Any]:
    """``sfmgnet serve`` with default settings but ``settings`` (SFMGNET_* variables)."""
    port = free_port()
    log = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the server
    env = {k: v for k, v in os.environ.items() if not k.startswith("SFMGNET_")}
    env.update(settings or {})
    process = subprocess.Popen([sys.executable, "-m", "sfmgnet.cli", "serve", "--port",
                                str(port), *args], env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while True:
        try:
            if httpx.get(f"{url}/readyz", timeout=2).status_code == 200:
                return process, url, log
        except httpx.HTTPError:
            pass
        if process.poll() is not None or time.monotonic() > deadline:
            log.seek(0)
            raise RuntimeError(log.read().decode()[-3000:])
        time.sleep(0.3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--predict-clients", type=int, default=1)
    parser.add_argument("--batch-clients", type=int, default=1)
    parser.add_argument("--model", default=None, help="default: the service's (sfmgnet.onnx)")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--bulk-on-engine-cpu", action="store_true",
                        help="serve with SFMGNET_BULK_ON_ENGINE_CPU=true (a scoring server)")
    args = parser.parse_args()
    process, url, log = start_server(
        ["--model", args.model] if args.model else [],
        {"SFMGNET_BULK_ON_ENGINE_CPU": "true"} if args.bulk_on_engine_cpu else None)
    try:
        row = asyncio.run(run(url, process.pid, args.seconds, args.predict_clients,
                              args.batch_clients))
    finally:
        process.terminate()
        process.wait(timeout=60)
    log.seek(0)
    output = log.read().decode()
    row["unhandled_errors"] = output.count("unhandled error")
    row["load_average"] = os.getloadavg()
    print(json.dumps(row, indent=2))
    if args.json:
        args.json.write_text(json.dumps(row, indent=2) + "\n")


if __name__ == "__main__":
    main()
