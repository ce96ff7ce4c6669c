"""Service settings: defaults, then environment variables (``SFMGNET_*``), then CLI flags."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path


def _env_int(name: str, default: int) -> int:
    value = os.environ.get(name)
    return default if value in (None, "") else int(value)


def read_api_keys(path: Path | None) -> tuple[str, ...]:
    """Keys from ``SFMGNET_API_KEYS`` (comma-separated) and/or a file (one per line, ``#``
    comments)."""
    keys = [k.strip() for k in os.environ.get("SFMGNET_API_KEYS", "").split(",") if k.strip()]
    if path is not None:
        for line in Path(path).read_text().splitlines():
            line = line.split("#", 1)[0].strip()
            if line:
                keys.append(line)
    return tuple(keys)


@dataclass(frozen=True)
class Settings:
    """Everything the app needs to start.

    Attributes:
        model_path: the exported graph (its card beside it).
        max_agents: agents per scene (more: 422); max_body_bytes: request body (more: 413).
        session_ttl_s: idle time after which a session is dropped; max_sessions: live
            sessions, least recently used evicted beyond it.
        api_keys: bearer tokens for /v1 (empty: no auth).
        ort_threads: ONNX Runtime intra-op threads.
        session_store: "memory" (one process) or a Redis URL shared by several processes.
        grpc_port: serve gRPC on this port too (None: REST only); grpc_host: its address.
        engine_cpu: run the engine's worker thread on this CPU only and the event loop on the
            others, so the engine keeps a core and its cache to itself (a 20-agent snapshot
            took 1.7 ms less of 10 on 2 cores, docs/benchmarks.md); None: no pinning.
            ``sfmgnet serve`` picks the last CPU when it runs one worker on two or more.
    """

    model_path: Path = Path("models/sfmgnet.onnx")
    max_agents: int = 512
    max_body_bytes: int = 4 * 1024 * 1024
    session_ttl_s: float = 300.0
    max_sessions: int = 10_000
    api_keys: tuple[str, ...] = field(default=(), repr=False)
    ort_threads: int = 1
    session_store: str = "memory"
    grpc_port: int | None = None
    grpc_host: str = "127.0.0.1"
    engine_cpu: int | None = None

    @classmethod
    def from_env(cls, **overrides: object) -> Settings:
        values: dict[str, object] = {
            "model_path": Path(os.environ.get("SFMGNET_MODEL", "models/sfmgnet.onnx")),
            "max_agents": _env_int("SFMGNET_MAX_AGENTS", 512),
            "max_body_bytes": _env_int("SFMGNET_MAX_BODY_BYTES", 4 * 1024 * 1024),
            "session_ttl_s": float(_env_int("SFMGNET_SESSION_TTL_S", 300)),
            "max_sessions": _env_int("SFMGNET_MAX_SESSIONS", 10_000),
            "api_keys": read_api_keys(None),
            "ort_threads": _env_int("SFMGNET_ORT_THREADS", 1),
            "session_store": os.environ.get("SFMGNET_SESSION_STORE", "memory"),
            "engine_cpu": (None if os.environ.get("SFMGNET_ENGINE_CPU", "") == ""
                           else int(os.environ["SFMGNET_ENGINE_CPU"])),
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)  # type: ignore[arg-type]
