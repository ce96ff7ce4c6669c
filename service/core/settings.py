"""Service settings: each default written once here; then the environment (``SFMGNET_*``),
then arguments (``sfmgnet serve``'s flags), each checked here.

``Settings()`` reads the environment (``uvicorn --factory service.api.app:app_from_env`` and every
worker of ``sfmgnet serve --workers N`` do); ``Settings(model_path=..., ...)`` overrides it.
An invalid value is a ``pydantic.ValidationError`` naming the setting and the reason.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from pydantic import AliasChoices, Field, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from service.core.allocator import MAX_MMAP_THRESHOLD_MIB
from sfmgnet.cpus import allowed_cpus

#: Session stores besides "memory": Redis URLs.
REDIS_SCHEMES = ("redis://", "rediss://", "unix://")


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


def read_api_keys_file(path: Path) -> list[str]:
    """One key per line, ``#`` comments."""
    keys = []
    for line in Path(path).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            keys.append(line)
    return keys


class Settings(BaseSettings):
    """Everything the app needs to start.

    Attributes:
        model_path: the exported graph, its card beside it (``SFMGNET_MODEL``).
        max_agents: agents per scene (more: 422); max_body_bytes: request body (more: 413).
        session_ttl_s: idle time after which a session is dropped [s]; max_sessions: live
            sessions in memory, least recently used evicted beyond it.
        api_keys: bearer tokens for /v1 (``SFMGNET_API_KEYS``, comma-separated; empty: no
            auth); api_keys_file: more of them, one per line.
        ort_threads: ONNX Runtime intra-op threads.
        session_store: "memory" (one process) or a Redis URL shared by several processes.
        workers: server processes (more than one needs the Redis store).
        grpc_port: serve gRPC on this port too (None: REST only); grpc_host: its address.
        engine_cpu: run the engine's worker thread on this CPU only and the event loop on the
            others, so the engine keeps a core and its cache to itself (a 20-agent snapshot
            took 1.7 ms less of 10 on 2 cores, docs/benchmarks.md); None: no pinning. Given
            as 'auto' (the last CPU when one worker runs on two or more), 'none' or a number;
            with several workers only 'auto' or 'none' (then none pins: they would share it).
        malloc_mmap_threshold_mib: glibc's mmap threshold, with its trim threshold twice it,
            set when the app starts unless the environment already tunes malloc
            (service/core/allocator.py, docs/benchmarks.md); 0 leaves glibc's defaults.
    """

    model_config = SettingsConfigDict(env_prefix="SFMGNET_", frozen=True, extra="ignore")

    model_path: Path = Field(Path("models/sfmgnet.onnx"),
                             validation_alias=AliasChoices("model_path", "SFMGNET_MODEL"))
    max_agents: int = Field(512, ge=1)
    max_body_bytes: int = Field(4 * 1024 * 1024, ge=1024)
    session_ttl_s: float = Field(300.0, ge=0)
    max_sessions: int = Field(10_000, ge=1)
    api_keys: Annotated[tuple[str, ...], NoDecode] = Field((), repr=False)
    api_keys_file: Path | None = None
    ort_threads: int = Field(1, ge=1)
    session_store: str = "memory"
    workers: int = Field(1, ge=1)
    grpc_port: int | None = Field(None, ge=1, le=65535)
    grpc_host: str = "127.0.0.1"
    engine_cpu: int | None = None
    malloc_mmap_threshold_mib: int = Field(32, ge=0, le=MAX_MMAP_THRESHOLD_MIB)

    @field_validator("api_keys", mode="before")
    @classmethod
    def _comma_separated(cls, value: Any) -> Any:
        if isinstance(value, str):
            return tuple(k.strip() for k in value.split(",") if k.strip())
        return value

    @field_validator("session_store")
    @classmethod
    def _known_store(cls, value: str) -> str:
        if value != "memory" and not value.startswith(REDIS_SCHEMES):
            raise ValueError(f"{value!r}; 'memory' or a Redis URL (redis://127.0.0.1:6379/0)")
        return value

    @model_validator(mode="before")
    @classmethod
    def _engine_cpu_for_the_workers(cls, data: Any) -> Any:
        if not isinstance(data, dict) or not isinstance(data.get("engine_cpu"), str):
            return data
        option = data["engine_cpu"]
        if int(data.get("workers", 1) or 1) > 1:
            if option.strip().lower() not in ("auto", "none", ""):
                raise ValueError("engine_cpu: several workers would share the one CPU; leave "
                                 "it 'auto' (no pinning with several workers)")
            return {**data, "engine_cpu": None}
        try:
            return {**data, "engine_cpu": parse_engine_cpu(option)}
        except ValueError as error:
            raise ValueError(f"engine_cpu: {error}") from None

    @model_validator(mode="after")
    def _servable(self) -> Settings:
        if self.workers > 1 and self.session_store == "memory":
            raise ValueError("workers: the in-memory session store lives in one process, so "
                             "several workers would each see different sessions; use a Redis "
                             "session_store (redis://HOST:PORT/DB)")
        if self.workers > 1 and self.grpc_port is not None:
            raise ValueError("grpc_port: gRPC is served by one process (run one replica per "
                             "port on the shared Redis store instead of several workers)")
        if self.api_keys_file is not None:
            try:
                keys = read_api_keys_file(self.api_keys_file)
            except OSError as error:
                raise ValueError(f"api_keys_file: {error}") from None
            object.__setattr__(self, "api_keys", (*self.api_keys, *keys))
            object.__setattr__(self, "api_keys_file", None)
        return self

    def environment(self) -> dict[str, str]:
        """These settings as the ``SFMGNET_*`` variables that rebuild them in a worker
        process (``uvicorn --factory``)."""
        values = {"SFMGNET_MODEL": str(self.model_path),
                  "SFMGNET_API_KEYS": ",".join(self.api_keys)}
        for name in ("max_agents", "max_body_bytes", "session_ttl_s", "max_sessions",
                     "ort_threads", "session_store", "malloc_mmap_threshold_mib"):
            values[f"SFMGNET_{name.upper()}"] = str(getattr(self, name))
        values["SFMGNET_ENGINE_CPU"] = "none" if self.engine_cpu is None else str(
            self.engine_cpu)
        return values
