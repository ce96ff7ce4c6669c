"""Service settings, resolved once: each default written here, then the environment
(``SFMGNET_<NAME>``, the field's name in capitals), then what the caller gives (``sfmgnet
serve``'s flags, only those typed), every value checked here.

``Settings()`` reads the environment (``uvicorn --factory service.api.app:app_from_env`` and
every worker of ``sfmgnet serve --workers N``); ``Settings(model=..., ...)`` overrides it. Only
the names of :data:`ENV_NAMES` are read. :func:`resolve_settings` is how a server starts: an
invalid value is a :class:`SettingsError` naming the variable (or the flag that gave it) and
the reason.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, ValidationError, ValidationInfo, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from service.core.allocator import MAX_MMAP_THRESHOLD_MIB
from sfmgnet.cpus import allowed_cpus
from sfmgnet.model_card import SHIPPED_MODEL

#: Session stores besides "memory": Redis URLs.
REDIS_SCHEMES = ("redis://", "rediss://", "unix://")
ENV_PREFIX = "SFMGNET_"


def parse_engine_cpu(option: str) -> int | None:
    """The CPU of the engine's latency lane for ``option``: 'auto' is the last CPU this
    process may use if it has two or more (the event loop keeps the others), 'none' (or empty)
    no pinning, or a CPU number.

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
    """Everything the service needs to start.

    Attributes:
        host, port: the HTTP address (``sfmgnet serve``).
        model: the exported graph, its card beside it.
        max_agents: agents per scene (more: 422); max_body_bytes: request body (more: 413).
        max_history_points: points of one agent's history (more: 422; of the points sent,
            the most recent ``scenes_in.HISTORY_LIMIT`` are used); max_destinations: per
            scene (each is one more goal hypothesis of every track); max_obstacles: segments
            and circles per scene; max_request_work: agent-futures of one request, agents ×
            (1 + modes + candidates) summed over its scenes (more: 413;
            service/core/limits.py).
        max_event_streams: viewer event streams open in all (more: 503);
            max_event_streams_per_key: of one API key (more: 429).
        session_ttl_s: idle time after which a session is dropped [s]; max_sessions: live
            sessions in memory, least recently used evicted beyond it.
        api_keys: bearer tokens for /v1 (comma-separated; empty: no auth); api_keys_file:
            more of them, one per line (read here, added to ``api_keys``).
        ort_threads: ONNX Runtime intra-op threads.
        session_store: "memory" (one process) or a Redis URL shared by several processes.
        workers: server processes (more than one needs the Redis store).
        grpc_port: serve gRPC on this port too (None: REST only); grpc_host: its address
            (None: ``host``).
        engine_cpu: run the engine's latency lane (service/core/engine_scheduler.py) on this
            CPU only and the event loop on the others, so small requests' engine calls keep a
            core and its cache to themselves (a 20-agent snapshot
            took 1.7 ms less of 10 on 2 cores, docs/benchmarks.md); None: no pinning. Given
            as 'auto' (the default: the last CPU when one worker runs on two or more), 'none'
            or a number; with several workers only 'auto' or 'none' (then none pins: they
            would share it).
        bulk_on_engine_cpu: let the engine's bulk lane (large requests' engine calls, at a
            low OS priority) run on the latency lane's CPU too, not only on the event loop's:
            on 2 cores the largest requests take half as long and batches of 50 × 20 agents
            with 2 in flight run ~1.4× faster, while a 20-agent snapshot's p99 under the
            largest requests rises from ~39 to ~56 ms (docs/benchmarks.md). For a scoring
            server; off (the default) keeps that CPU for small requests. No effect unpinned.
        malloc_mmap_threshold_mib: glibc's mmap threshold, with its trim threshold twice it,
            set when the app starts unless the environment already tunes malloc
            (service/core/allocator.py, docs/benchmarks.md); 0 leaves glibc's defaults.
    """

    model_config = SettingsConfigDict(env_prefix=ENV_PREFIX, frozen=True, extra="forbid")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=1, le=65535)
    model: Path = Field(SHIPPED_MODEL, validate_default=True)
    max_agents: int = Field(512, ge=1)
    max_body_bytes: int = Field(4 * 1024 * 1024, ge=1024)
    max_history_points: int = Field(1000, ge=2)
    max_destinations: int = Field(16, ge=0)
    max_obstacles: int = Field(256, ge=0)
    max_request_work: int = Field(16_384, ge=1)
    max_event_streams: int = Field(128, ge=1)
    max_event_streams_per_key: int = Field(16, ge=1)
    session_ttl_s: float = Field(300.0, ge=0)
    max_sessions: int = Field(10_000, ge=1)
    api_keys: Annotated[tuple[str, ...], NoDecode] = Field((), repr=False)
    api_keys_file: Path | None = None
    ort_threads: int = Field(1, ge=1)
    session_store: str = "memory"
    workers: int = Field(1, ge=1)
    grpc_port: int | None = Field(None, ge=1, le=65535)
    grpc_host: str | None = None
    engine_cpu: int | None = Field("auto", validate_default=True)  # type: ignore[assignment]
    bulk_on_engine_cpu: bool = False
    malloc_mmap_threshold_mib: int = Field(32, ge=0, le=MAX_MMAP_THRESHOLD_MIB)

    @field_validator("api_keys", mode="before")
    @classmethod
    def _comma_separated(cls, value: Any) -> Any:
        if isinstance(value, str):
            return tuple(k.strip() for k in value.split(",") if k.strip())
        return value

    @field_validator("model")
    @classmethod
    def _a_file(cls, value: Path) -> Path:
        if not value.is_file():
            raise ValueError(f"no such file: {value} (run `sfmgnet export`)")
        return value

    @field_validator("session_store")
    @classmethod
    def _known_store(cls, value: str) -> str:
        if value != "memory" and not value.startswith(REDIS_SCHEMES):
            raise ValueError(f"{value!r}; 'memory' or a Redis URL (redis://127.0.0.1:6379/0)")
        return value

    @field_validator("engine_cpu", mode="before")
    @classmethod
    def _engine_cpu_for_the_workers(cls, value: Any, info: ValidationInfo) -> int | None:
        option = "none" if value is None else str(value)
        if info.data.get("workers", 1) > 1:  # declared before engine_cpu, so checked already
            if option.strip().lower() not in ("auto", "none", ""):
                raise ValueError("several workers would share the one CPU; leave it 'auto' (no "
                                 "pinning with several workers)")
            return None
        return parse_engine_cpu(option)

    @model_validator(mode="after")
    def _servable(self) -> Settings:
        if self.workers > 1 and self.session_store == "memory":
            raise ValueError("workers: the in-memory session store lives in one process, so "
                             "several workers would each see different sessions; use a Redis "
                             "session_store (redis://HOST:PORT/DB)")
        if self.max_request_work < self.max_agents:
            raise ValueError(f"max_request_work: {self.max_request_work} would refuse a "
                             f"scene of max_agents = {self.max_agents} agents")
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

    @property
    def grpc_address(self) -> str:
        """Where gRPC listens: ``grpc_host`` (default ``host``) and ``grpc_port``."""
        return f"{self.grpc_host or self.host}:{self.grpc_port}"

    def environment(self) -> dict[str, str]:
        """These settings as the variables that rebuild them in a worker process (``uvicorn
        --factory``): every setting, the API keys read from a file included."""
        values = {}
        for name in type(self).model_fields:
            value = getattr(self, name)
            if name == "api_keys":
                value = ",".join(value)
            elif name == "engine_cpu" and value is None:
                value = "none"
            if value is not None:
                values[env_name(name)] = str(value)
        return values


def env_name(setting: str) -> str:
    """The variable of a setting: ``grpc_port`` → ``SFMGNET_GRPC_PORT``."""
    return ENV_PREFIX + setting.upper()


#: Every variable the settings read, and nothing else.
ENV_NAMES = tuple(env_name(name) for name in Settings.model_fields)


class SettingsError(ValueError):
    """Settings that cannot start a server; the message names each variable (or flag) at
    fault and why, one per line."""


def resolve_settings(given: Mapping[str, Any] | None = None,
                     flags: Mapping[str, str] | None = None) -> Settings:
    """The settings of a server: the environment, overridden by ``given`` (setting → value,
    only what the caller was told).

    Args:
        flags: setting → the name it was given under (``--grpc-port``), for the errors.

    Raises:
        SettingsError: naming, for each invalid setting, its flag if it was given, else its
            variable, and the reason.
    """
    given = dict(given or {})
    try:
        return Settings(**given)
    except ValidationError as error:
        names = {name: (flags or {}).get(name, env_name(name)) if name in given
                 else env_name(name) for name in Settings.model_fields}
        raise SettingsError("\n".join(_named(item, names) for item in error.errors())) from None


def _named(item: Mapping[str, Any], names: Mapping[str, str]) -> str:
    """One pydantic error as ``NAME: reason (got 'value')``; a cross-field rule names its
    field at the start of its message."""
    message = str(item.get("msg", "invalid")).removeprefix("Value error, ")
    location = item.get("loc") or ()
    field = str(location[0]) if location else message.split(":", 1)[0]
    message = message.removeprefix(f"{field}: ")
    value = item.get("input")
    shown = (f" (got {value!r})" if location and field != "api_keys"
             and isinstance(value, str | int | float) and repr(value) not in message else "")
    return f"{names.get(field, field)}: {message}{shown}"
