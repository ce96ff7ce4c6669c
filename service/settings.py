"""Service settings: defaults, then environment variables (``SFMGNET_*``), then CLI flags."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from service.allocator import MAX_MMAP_THRESHOLD_MIB
from sfmgnet.engine import allowed_cpus


def _env_int(name: str, default: int) -> int:
    value = os.environ.get(name)
    return default if value in (None, "") else int(value)


def parse_engine_cpu(option: str) -> int | None:
    """The engine worker's CPU for ``option``: 'auto' is the last CPU this process may use if
    it has two or more (the event loop keeps the others), 'none' (or empty) no pinning, or a
    CPU number.

    Raises:
        ValueError: anything else, or a CPU this process may not use or that leaves no other.
    """
    allowed = allowed_cpus()
    option = option.strip().lower()
    if option in ("", "none") or (option == "auto" and (allowed is None or len(allowed) < 2)):
        return None
    if option == "auto":
        return max(allowed)  # type: ignore[arg-type]
    try:
        cpu = int(option)
    except ValueError:
        raise ValueError(f"{option!r}; 'auto', 'none' or a CPU number") from None
    if allowed is not None and (cpu not in allowed or len(allowed) < 2):
        raise ValueError(f"{cpu}; this process runs on CPUs {sorted(allowed)}, and the event "
                         "loop needs one of the others")
    return cpu


def _env_engine_cpu() -> int | None:
    try:
        return parse_engine_cpu(os.environ.get("SFMGNET_ENGINE_CPU", "none"))
    except ValueError as error:
        raise ValueError(f"SFMGNET_ENGINE_CPU: {error}") from None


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
            ``sfmgnet serve --engine-cpu`` (default 'auto': the last CPU when it runs one worker
            on two or more) wins over ``SFMGNET_ENGINE_CPU`` (default 'none'), which
            ``uvicorn --factory service.app:app_from_env`` reads.
        malloc_mmap_threshold_mib: glibc's mmap threshold, with its trim threshold twice it,
            set when the app starts unless the environment already tunes malloc
            (service/allocator.py, docs/benchmarks.md); 0 leaves glibc's defaults.
            ``SFMGNET_MALLOC_MMAP_THRESHOLD_MIB``, default 32.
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
    malloc_mmap_threshold_mib: int = 32

    def __post_init__(self) -> None:
        if not 0 <= self.malloc_mmap_threshold_mib <= MAX_MMAP_THRESHOLD_MIB:
            raise ValueError(f"malloc_mmap_threshold_mib (SFMGNET_MALLOC_MMAP_THRESHOLD_MIB) "
                             f"{self.malloc_mmap_threshold_mib}: 0 (glibc's defaults) or 1.."
                             f"{MAX_MMAP_THRESHOLD_MIB}")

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
            "engine_cpu": _env_engine_cpu(),
            "malloc_mmap_threshold_mib": _env_int("SFMGNET_MALLOC_MMAP_THRESHOLD_MIB", 32),
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)  # type: ignore[arg-type]
