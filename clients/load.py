"""A bounded load run against a running service: many sessions, each sending its next snapshot
when the previous one answered, paced to a total request rate, for a fixed time; with the
server's memory sampled while it runs.

Used by ``benchmarks/bench_load.py`` and by the load test in CI.
"""

from __future__ import annotations

import asyncio
import json
import statistics
import time
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

#: Walkers in every snapshot.
AGENTS = 3
#: Snapshots a session sends before the generator moves on to a new session name, so that old
#: sessions go idle and expire while the run goes on.
SNAPSHOTS_PER_SESSION = 20


def rss_mb(pid: int) -> float:
    """Resident memory of a process and its children [MB] (Linux)."""
    total = 0
    pids = [pid]
    children = Path(f"/proc/{pid}/task/{pid}/children")
    if children.is_file():
        pids += [int(p) for p in children.read_text().split()]
    for p in pids:
        try:
            lines = Path(f"/proc/{p}/status").read_text().splitlines()
        except FileNotFoundError:  # a worker that just exited
            continue
        total += sum(int(line.split()[1]) for line in lines if line.startswith("VmRSS:"))
    return total / 1024


def snapshot(session: int, k: int) -> dict[str, Any]:
    t = 0.4 * k
    return {"timestamp": t, "agents": [
        {"id": str(a), "position": [1.3 * t + 2.0 * a, 0.5 * session + 1.5 * a]}
        for a in range(AGENTS)]}


class Connection:
    """One keep-alive HTTP/1.1 connection that POSTs JSON and reads the answer: a load
    generator this cheap (tens of µs a request) leaves the two cores to the server. httpx
    spent about 2 ms of CPU a request here and, with 100 requests in flight in one pool,
    became the bottleneck itself past 200 requests/s."""

    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def post(self, path: str, body: dict[str, Any]) -> tuple[int, bytes]:
        if self.writer is None or self.writer.is_closing():
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        payload = json.dumps(body).encode()
        self.writer.write(f"POST {path} HTTP/1.1\r\nHost: {self.host}\r\n"
                          f"Content-Type: application/json\r\nContent-Length: {len(payload)}"
                          "\r\n\r\n".encode() + payload)
        await self.writer.drain()
        assert self.reader is not None
        head = await self.reader.readuntil(b"\r\n\r\n")
        lines = head.decode("latin-1").split("\r\n")
        status = int(lines[0].split()[1])
        headers = dict(line.split(": ", 1) for line in lines[1:] if ": " in line)
        length = int(next(v for k, v in headers.items() if k.lower() == "content-length"))
        content = await self.reader.readexactly(length)
        if any(k.lower() == "connection" and v.lower() == "close" for k, v in headers.items()):
            self.close()
        return status, content

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


async def load(url: str, rate: float, sessions: int, seconds: float, tag: str,
               server_pid: int | None = None, sample_every_s: float = 5.0) -> dict[str, Any]:
    """Run the load and return what it measured: requests, achieved rate, errors by kind
    (status code or exception) with a few examples, p50/p99 latency [ms], and, given the
    server's pid, its RSS [MB] sampled every ``sample_every_s`` from the start."""
    latencies: list[float] = []
    errors: dict[str, int] = {}
    details: list[str] = []
    period = sessions / rate  # each session's pace
    stop = time.perf_counter() + seconds
    generation = [0] * sessions  # sessions are renamed every 20 snapshots: old ones expire
    parsed = urlsplit(url)
    rss_samples: list[tuple[float, float]] = []

    async def run(s: int) -> None:
        # One connection per session, as separate robots would have.
        connection = Connection(parsed.hostname or "127.0.0.1", parsed.port or 80)
        k = 0
        next_due = time.perf_counter() + period * s / sessions
        try:
            while time.perf_counter() < stop:
                await asyncio.sleep(max(0.0, next_due - time.perf_counter()))
                next_due += period
                if k == SNAPSHOTS_PER_SESSION:
                    generation[s] += 1
                    k = 0
                sent = time.perf_counter()
                try:
                    status, content = await asyncio.wait_for(connection.post(
                        f"/v1/sessions/{tag}-s{s}-g{generation[s]}/snapshots", snapshot(s, k)),
                        timeout=30)
                    latencies.append(time.perf_counter() - sent)
                    if status != 200:
                        errors[str(status)] = errors.get(str(status), 0) + 1
                        if len(details) < 5:
                            details.append(content[:300].decode(errors="replace"))
                except (TimeoutError, OSError, asyncio.IncompleteReadError, ValueError) as error:
                    errors[type(error).__name__] = errors.get(type(error).__name__, 0) + 1
                    if len(details) < 5:
                        details.append(repr(error))
                    connection.close()
                k += 1
        finally:
            connection.close()

    async def sample_memory() -> None:
        while server_pid is not None and time.perf_counter() < stop:
            rss_samples.append((time.perf_counter() - started, rss_mb(server_pid)))
            await asyncio.sleep(sample_every_s)

    started = time.perf_counter()
    await asyncio.gather(sample_memory(), *(run(s) for s in range(sessions)))
    elapsed = time.perf_counter() - started
    ordered = sorted(latencies)
    return {"requests": len(latencies), "requests_per_s": len(latencies) / elapsed,
            "errors": errors, "error_examples": details, "p50_ms": 1e3 * statistics.median(ordered),
            "p99_ms": 1e3 * ordered[int(0.99 * (len(ordered) - 1))],
            "rss_mb": [[round(t, 1), round(m, 1)] for t, m in rss_samples]}
