"""The service over HTTP on loopback: a 20-agent session snapshot at a steady request rate, and
/v1/batch throughput; the same requests with the engine replaced by constant velocity, so the
serving overhead shows as a ratio.

Each engine runs in its own server process, started as ``sfmgnet serve`` starts it (one
worker, the engine's worker thread pinned to the last CPU, uvicorn with httptools); this
process is only the client. Snapshot latency is measured twice: with httpx, the Python client
most callers use (about 1 ms of its own per request), and with a minimal keep-alive HTTP/1.1
client (clients/load.py), which shows the server's own latency. /v1/batch throughput is
measured one request at a time and with two in flight (a scorer with many scenes keeps the
server's two cores busy: one request's parsing and answer overlap the other's engine call).
Both shipped graphs (the network every 0.1 s, and once per 0.4 s), the first again with its
card's ``spread`` removed (answers without covariances: what stating the spread costs), then
constant velocity.

Run: .venv/bin/python benchmarks/bench_service.py [--rate 50] [--seconds 20] [--json PATH]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import orjson
import uvicorn

from clients.load import Connection
from service.api.app import create_app
from service.core.settings import Settings
from service.server import uvicorn_options
from sfmgnet.contract import HORIZON_STEPS, PREDICTED_FORCES
from sfmgnet.engine import SceneInput, ScenePrediction
from sfmgnet.model_card import ModelCard

N_AGENTS = 20


class ConstantVelocityEngine:
    """Stands in for the engine: the window's last displacement carried on, zero forces."""

    def __init__(self) -> None:
        self.card = ModelCard(version="cv", onnx_sha256="0" * 64, contract={},
                              goal_source="heading3")
        self.window_steps = 10
        self.sha256 = "0" * 64
        self.ready = True

    parallel_calls = 1

    def predict(self, scenes: list[SceneInput], module_mask: Any = None, parallel: bool = True
                ) -> list[ScenePrediction]:
        out = []
        for scene in scenes:
            velocity = (scene.window[:, -1] - scene.window[:, -2]) / 0.1
            t = (np.arange(1, HORIZON_STEPS + 1) * 0.4)[None, :, None]
            positions = scene.window[:, -1][:, None] + t * velocity[:, None]
            velocities = np.broadcast_to(velocity[:, None], positions.shape)
            forces = np.zeros((scene.n_agents, HORIZON_STEPS, len(PREDICTED_FORCES), 2))
            out.append(ScenePrediction(positions, velocities, forces))
        return out

    def describe(self) -> dict[str, Any]:
        return self.card.to_json()


def serve_constant_velocity(port: int) -> None:
    """A server process like ``sfmgnet serve``'s, with the constant-velocity engine."""
    settings = Settings(port=port)  # engine_cpu 'auto', as `sfmgnet serve`
    options = {**uvicorn_options("127.0.0.1", port), "log_level": "warning"}
    uvicorn.run(create_app(settings, engine=ConstantVelocityEngine()), **options)


def start_server(args: list[str], port: int) -> subprocess.Popen:
    """A server process (``sfmgnet serve`` with ``args``, or this file's constant-velocity
    one), once it answers /readyz."""
    command = ([sys.executable, "-m", "sfmgnet.cli", "serve", "--port", str(port), *args]
               if args else [sys.executable, __file__, "--serve-cv", str(port)])
    log = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the server
    process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120
    while True:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=2).status_code == 200:
                return process
        except httpx.HTTPError:
            pass
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            log.seek(0)
            raise RuntimeError(f"server {command} did not start:\n{log.read().decode()[-3000:]}")
        time.sleep(0.3)


def model_without_spread(folder: Path) -> Path:
    """A copy of the shipped graph (and its compiled buckets) in ``folder`` whose card has no
    ``spread``: the same predictions, no covariances."""
    import dataclasses
    import shutil

    for path in Path("models").glob("sfmgnet.*"):
        if path.suffix in (".onnx", ".vmfb"):
            shutil.copy(path, folder / path.name)
    card = ModelCard.read(Path("models/sfmgnet.json"))
    dataclasses.replace(card, spread=None).write(folder / "sfmgnet.json")
    return folder / "sfmgnet.onnx"


def walkers(t: float, n: int = N_AGENTS) -> list[dict[str, Any]]:
    rng = np.random.default_rng(0)
    start = rng.uniform(-6, 6, (n, 2))
    velocity = rng.normal(0, 1, (n, 2))
    velocity *= 1.3 / np.linalg.norm(velocity, axis=1, keepdims=True)
    return [{"id": str(i), "position": (start[i] + velocity[i] * t).tolist()} for i in range(n)]


def latency_summary(latencies: list[float]) -> dict[str, float]:
    ordered = sorted(latencies[2:])  # the first two warm the session up
    return {"requests": len(latencies), "median_ms": 1e3 * statistics.median(ordered),
            "p99_ms": 1e3 * ordered[int(0.99 * (len(ordered) - 1))]}


def session_latency(url: str, rate: float, seconds: float) -> dict[str, float]:
    """Snapshots of one session paced at ``rate``, each timed around httpx's ``post``."""
    latencies = []
    with httpx.Client(base_url=url, timeout=10) as client:
        period = 1.0 / rate
        started = time.perf_counter()
        n = 0
        while time.perf_counter() - started < seconds:
            due = started + n * period
            time.sleep(max(0.0, due - time.perf_counter()))
            body = {"timestamp": n * period, "agents": walkers(n * period)}
            sent = time.perf_counter()
            response = client.post("/v1/sessions/bench/snapshots", json=body)
            latencies.append(time.perf_counter() - sent)
            assert response.status_code == 200, response.text
            n += 1
        client.delete("/v1/sessions/bench")
    return latency_summary(latencies)


def session_latency_minimal_client(port: int, rate: float, seconds: float) -> dict[str, float]:
    """The same snapshots through one raw keep-alive connection (clients/load.py)."""

    async def run() -> list[float]:
        connection = Connection("127.0.0.1", port)
        latencies, period = [], 1.0 / rate
        started, n = time.perf_counter(), 0
        while time.perf_counter() - started < seconds:
            await asyncio.sleep(max(0.0, started + n * period - time.perf_counter()))
            body = {"timestamp": n * period, "agents": walkers(n * period)}
            sent = time.perf_counter()
            status, content = await connection.post("/v1/sessions/bench-raw/snapshots", body)
            latencies.append(time.perf_counter() - sent)
            assert status == 200, content[:300]
            n += 1
        connection.close()
        return latencies

    return latency_summary(asyncio.run(run()))


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of process ``pid`` so far [s] (None where /proc is missing)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def batch_throughput(url: str, scenes_per_request: int, requests: int,
                     in_flight: int = 1, server_pid: int | None = None) -> dict[str, float]:
    """/v1/batch bodies of ``scenes_per_request`` scenes × 20 agents with 4 observations each,
    ``requests`` of them per client, from ``in_flight`` clients at once (one thread and
    keep-alive connection each). The body is encoded once, as a scorer that has its scenes
    ready would send it: the client's JSON encoding (11 ms per body with the stdlib) is not
    the server's work, and on this 2-core machine it would compete with the server."""
    scene = {"agents": [{"id": a["id"], "history": [[t, *walkers(t)[int(a["id"])]["position"]]
                                                     for t in (0.0, 0.4, 0.8, 1.2)]}
                        for a in walkers(0.0)]}
    content = orjson.dumps({"scenes": [scene] * scenes_per_request})
    headers = {"content-type": "application/json"}

    def client_loop(n: int) -> None:
        with httpx.Client(base_url=url, timeout=120) as client:
            for _ in range(n):
                response = client.post("/v1/batch", content=content, headers=headers)
                assert response.status_code == 200, response.text[:300]

    client_loop(1)  # warm-up
    server_cpu = None if server_pid is None else cpu_seconds(server_pid)
    with ThreadPoolExecutor(in_flight) as pool:
        started, client_cpu = time.perf_counter(), time.process_time()
        list(pool.map(client_loop, [requests] * in_flight))
        seconds, client_cpu = time.perf_counter() - started, time.process_time() - client_cpu
    n = in_flight * requests
    row = {"in_flight": in_flight, "requests": n, "seconds": seconds,
           "agent_horizons_per_s": n * scenes_per_request * N_AGENTS / seconds,
           "client_cpu_ms_per_request": 1e3 * client_cpu / n}
    if server_cpu is not None and (after := cpu_seconds(server_pid)) is not None:
        row["server_cpu_ms_per_request"] = 1e3 * (after - server_cpu) / n
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--serve-cv", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve_cv is not None:
        serve_constant_velocity(args.serve_cv)
        return
    results: dict[str, Any] = {"rate_per_s": args.rate, "agents": N_AGENTS}
    unspread = model_without_spread(Path(tempfile.mkdtemp(prefix="sfmgnet-no-spread-")))
    servers = (("sfmgnet", ["--model", "models/sfmgnet.onnx"], 8731),
               ("sfmgnet without spread", ["--model", str(unspread)], 8734),
               ("sfmgnet-fast", ["--model", "models/sfmgnet-fast.onnx"], 8732),
               ("cv engine", [], 8733))
    for name, serve_args, port in servers:
        process = start_server(serve_args, port)
        url = f"http://127.0.0.1:{port}"
        try:
            results[name] = {
                "snapshot": session_latency(url, args.rate, args.seconds),
                "snapshot_minimal_client": session_latency_minimal_client(port, args.rate,
                                                                          args.seconds),
                "batch_50x20": batch_throughput(url, 50, 10, server_pid=process.pid),
                "batch_50x20_2_in_flight": batch_throughput(url, 50, 10, in_flight=2,
                                                            server_pid=process.pid)}
        finally:
            process.terminate()
            process.wait(timeout=30)
        row = results[name]
        print(f"{name}: snapshot median {row['snapshot']['median_ms']:.1f} ms, p99 "
              f"{row['snapshot']['p99_ms']:.1f} ms (httpx; minimal client "
              f"{row['snapshot_minimal_client']['median_ms']:.1f} / "
              f"{row['snapshot_minimal_client']['p99_ms']:.1f} ms) over "
              f"{row['snapshot']['requests']} requests at {args.rate:.0f}/s; batch "
              f"{row['batch_50x20']['agent_horizons_per_s']:.0f} agent-horizons/s one at a "
              f"time, {row['batch_50x20_2_in_flight']['agent_horizons_per_s']:.0f} with 2 in "
              f"flight (CPU per request: server "
              f"{row['batch_50x20_2_in_flight'].get('server_cpu_ms_per_request', float('nan')):.0f}"
              f" ms, client {row['batch_50x20_2_in_flight']['client_cpu_ms_per_request']:.0f}"
              " ms)")
    results["overhead_ratio_median"] = {
        name: results[name]["snapshot"]["median_ms"] / results["cv engine"]["snapshot"][
            "median_ms"] for name in ("sfmgnet", "sfmgnet-fast")}
    results["spread_cost_ratio_median"] = (results["sfmgnet"]["snapshot"]["median_ms"]
                                           / results["sfmgnet without spread"]["snapshot"][
                                               "median_ms"])
    print(f"stating the spread: snapshot median x{results['spread_cost_ratio_median']:.3f}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
