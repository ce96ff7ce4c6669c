"""The service over HTTP on loopback: a 20-agent session snapshot at a steady request rate, and
/v1/batch throughput; the same requests with the engine replaced by constant velocity, so the
serving overhead shows as a ratio.

Both shipped graphs (the network every 0.1 s, and once per 0.4 s), then constant velocity;
the engine as the service builds it (one intra-op thread, chunks of a batch in parallel).

Run: .venv/bin/python benchmarks/bench_service.py [--rate 50] [--seconds 20] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import uvicorn

from service.app import create_app
from service.settings import Settings
from sfmgnet.contract import HORIZON_STEPS, PREDICTED_FORCES
from sfmgnet.engine import Engine, SceneInput, ScenePrediction

N_AGENTS = 20


class ConstantVelocityEngine:
    """Stands in for the engine: the window's last displacement carried on, zero forces."""

    def __init__(self) -> None:
        self.card = {"version": "cv", "goal_source": "heading3"}
        self.sha256 = "0" * 64
        self.ready = True

    def predict(self, scenes: list[SceneInput], module_mask: Any = None) -> list[ScenePrediction]:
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
        return self.card


def serve(engine: Any, port: int) -> uvicorn.Server:
    app = create_app(Settings(model_path=Path("models/sfmgnet.onnx")), engine=engine)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    threading.Thread(target=server.run, daemon=True).start()
    while not server.started:
        time.sleep(0.05)
    return server


def walkers(t: float, n: int = N_AGENTS) -> list[dict[str, Any]]:
    rng = np.random.default_rng(0)
    start = rng.uniform(-6, 6, (n, 2))
    velocity = rng.normal(0, 1, (n, 2))
    velocity *= 1.3 / np.linalg.norm(velocity, axis=1, keepdims=True)
    return [{"id": str(i), "position": (start[i] + velocity[i] * t).tolist()} for i in range(n)]


def session_latency(url: str, rate: float, seconds: float) -> dict[str, float]:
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
    ordered = sorted(latencies[2:])  # the first two warm the session up
    return {"requests": len(latencies), "median_ms": 1e3 * statistics.median(ordered),
            "p99_ms": 1e3 * ordered[int(0.99 * (len(ordered) - 1))]}


def batch_throughput(url: str, scenes_per_request: int, requests: int) -> dict[str, float]:
    scene = {"agents": [{"id": a["id"], "history": [[t, *walkers(t)[int(a["id"])]["position"]]
                                                     for t in (0.0, 0.4, 0.8, 1.2)]}
                        for a in walkers(0.0)]}
    body = {"scenes": [scene] * scenes_per_request}
    with httpx.Client(base_url=url, timeout=120) as client:
        client.post("/v1/batch", json=body)
        started = time.perf_counter()
        for _ in range(requests):
            assert client.post("/v1/batch", json=body).status_code == 200
        seconds = time.perf_counter() - started
    horizons = requests * scenes_per_request * N_AGENTS
    return {"seconds": seconds, "agent_horizons_per_s": horizons / seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    results: dict[str, Any] = {"rate_per_s": args.rate, "agents": N_AGENTS}
    engines = (("sfmgnet", Engine(Path("models/sfmgnet.onnx")), 8731),
               ("sfmgnet-fast", Engine(Path("models/sfmgnet-fast.onnx")), 8732),
               ("cv engine", ConstantVelocityEngine(), 8733))
    for name, engine, port in engines:
        server = serve(engine, port)
        url = f"http://127.0.0.1:{port}"
        results[name] = {"snapshot": session_latency(url, args.rate, args.seconds),
                         "batch_50x20": batch_throughput(url, 50, 5)}
        server.should_exit = True
        row = results[name]
        print(f"{name}: snapshot median {row['snapshot']['median_ms']:.1f} ms, p99 "
              f"{row['snapshot']['p99_ms']:.1f} ms over {row['snapshot']['requests']} requests "
              f"at {args.rate:.0f}/s; batch {row['batch_50x20']['agent_horizons_per_s']:.0f} "
              "agent-horizons/s")
        time.sleep(0.5)
    results["overhead_ratio_median"] = {
        name: results[name]["snapshot"]["median_ms"] / results["cv engine"]["snapshot"][
            "median_ms"] for name in ("sfmgnet", "sfmgnet-fast")}
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
