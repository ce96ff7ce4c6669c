"""A bounded load run on loopback: many sessions, each sending its next snapshot when the
previous answered, paced to a total request rate, for a fixed time; against the in-memory
store (1 worker) and Redis (1 and 2 workers). Records achieved throughput, errors, p50/p99
latency, and the server's RSS at the start and the end (sessions expire during the run).

Run: .venv/bin/python benchmarks/bench_load.py [--rate 200] [--sessions 100] [--seconds 60]
     [--model models/sfmgnet-fast.onnx]
Needs redis-server on PATH for the Redis rows.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx

from clients.load import AGENTS, load, rss_mb


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(args: list[str], env: dict[str, str]) -> tuple[subprocess.Popen, str]:
    port = free_port()
    process = subprocess.Popen([sys.executable, "-m", "sfmgnet.cli", "serve", "--port",
                                str(port), *args], env={**os.environ, **env},
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                return process, url
        except httpx.TransportError:
            pass
        time.sleep(0.3)
    process.kill()
    raise RuntimeError(f"server {args} did not start")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--sessions", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--only-redis", action="store_true")
    parser.add_argument("--model", type=Path, default=Path("models/sfmgnet.onnx"),
                        help="the graph the servers load")
    args = parser.parse_args()
    env = {"SFMGNET_SESSION_TTL_S": "10"}
    results: dict[str, Any] = {"model": str(args.model),
                               "target_rate_per_s": args.rate, "sessions": args.sessions,
                               "seconds": args.seconds, "agents_per_snapshot": AGENTS}
    runs = [] if args.only_redis else [("in-memory, 1 worker", [], None)]
    redis = None
    if shutil.which("redis-server"):
        redis_port = free_port()
        redis = subprocess.Popen(["redis-server", "--port", str(redis_port), "--save", "",
                                  "--appendonly", "no"], stdout=subprocess.DEVNULL)
        time.sleep(0.5)
        store = f"redis://127.0.0.1:{redis_port}/0"
        runs += [] if args.only_redis else [("redis, 1 worker", ["--session-store", store],
                                              None)]
        runs += [("redis, 2 workers", ["--session-store", store, "--workers", "2"], None)]
    try:
        for n, (name, serve_args, _) in enumerate(runs):
            process, url = start(["--model", str(args.model), *serve_args], env)
            before = rss_mb(process.pid)
            # Each run its own session names: runs share one Redis.
            row = asyncio.run(load(url, args.rate, args.sessions, args.seconds, f"run{n}",
                                  server_pid=process.pid))
            row["rss_mb_start"], row["rss_mb_end"] = before, rss_mb(process.pid)
            process.terminate()
            process.wait(timeout=60)
            results[name] = row
            print(f"{name}: {row['requests_per_s']:.1f} req/s of {args.rate:.0f}, "
                  f"errors {row['errors'] or 0}, p50 {row['p50_ms']:.1f} ms, p99 "
                  f"{row['p99_ms']:.1f} ms, RSS {row['rss_mb_start']:.0f} -> "
                  f"{row['rss_mb_end']:.0f} MB")
    finally:
        if redis is not None:
            redis.kill()
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
