"""A bounded load run on loopback: many sessions, each sending its next snapshot when the
previous answered, paced to a total request rate, for a fixed time; against the in-memory
store (1 worker) and Redis (1 and 2 workers). Records achieved throughput, errors, p50/p99
latency, and the server's RSS at the start and the end (sessions expire during the run).

Run: .venv/bin/python benchmarks/bench_load.py [--rate 200] [--sessions 100] [--seconds 60]
Needs redis-server on PATH for the Redis rows.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import shutil
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx

AGENTS = 3


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_mb(pid: int) -> float:
    """Resident memory of a process and its children [MB]."""
    total = 0
    pids = [pid] + [int(p) for p in subprocess.run(
        ["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()]
    for p in pids:
        for line in Path(f"/proc/{p}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                total += int(line.split()[1])
    return total / 1024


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


def snapshot(session: int, k: int) -> dict[str, Any]:
    t = 0.4 * k
    return {"timestamp": t, "agents": [
        {"id": str(a), "position": [1.3 * t + 2.0 * a, 0.5 * session + 1.5 * a]}
        for a in range(AGENTS)]}


async def load(url: str, rate: float, sessions: int, seconds: float, tag: str
               ) -> dict[str, Any]:
    latencies: list[float] = []
    errors: dict[str, int] = {}
    details: list[str] = []
    period = sessions / rate  # each session's pace
    stop = time.perf_counter() + seconds
    generation = [0] * sessions  # sessions are renamed every 20 snapshots: old ones expire

    async def run(http: httpx.AsyncClient, s: int) -> None:
        k = 0
        next_due = time.perf_counter() + period * s / sessions
        while time.perf_counter() < stop:
            await asyncio.sleep(max(0.0, next_due - time.perf_counter()))
            next_due += period
            if k == 20:
                generation[s] += 1
                k = 0
            sent = time.perf_counter()
            try:
                response = await http.post(f"/v1/sessions/{tag}-s{s}-g{generation[s]}/snapshots",
                                           json=snapshot(s, k))
                latencies.append(time.perf_counter() - sent)
                if response.status_code != 200:
                    errors[str(response.status_code)] = errors.get(
                        str(response.status_code), 0) + 1
                    if len(details) < 5:
                        details.append(response.text[:300])
            except httpx.HTTPError as error:
                errors[type(error).__name__] = errors.get(type(error).__name__, 0) + 1
            k += 1

    limits = httpx.Limits(max_connections=sessions, max_keepalive_connections=sessions)
    async with httpx.AsyncClient(base_url=url, timeout=30, limits=limits) as http:
        started = time.perf_counter()
        await asyncio.gather(*(run(http, s) for s in range(sessions)))
        elapsed = time.perf_counter() - started
    ordered = sorted(latencies)
    return {"requests": len(latencies), "requests_per_s": len(latencies) / elapsed,
            "errors": errors, "error_examples": details, "p50_ms": 1e3 * statistics.median(ordered),
            "p99_ms": 1e3 * ordered[int(0.99 * (len(ordered) - 1))]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--sessions", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--only-redis", action="store_true")
    args = parser.parse_args()
    env = {"SFMGNET_SESSION_TTL_S": "10"}
    results: dict[str, Any] = {"target_rate_per_s": args.rate, "sessions": args.sessions,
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
            process, url = start(serve_args, env)
            before = rss_mb(process.pid)
            # Each run its own session names: runs share one Redis.
            row = asyncio.run(load(url, args.rate, args.sessions, args.seconds, f"run{n}"))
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
