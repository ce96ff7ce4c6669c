"""Settings resolved once and right: every documented variable is read under ``sfmgnet
serve`` (a flag only when typed), nothing else is, and an invalid value stops the start naming
the variable and the reason."""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from service.core.settings import ENV_NAMES, SettingsError, resolve_settings
from sfmgnet.cli import build_parser, main
from sfmgnet.cli.serve import given_settings
from sfmgnet.cpus import allowed_cpus

#: A valid value other than the default for each variable, and the setting it must give.
VALUES = {
    "SFMGNET_HOST": ("0.0.0.0", "host", "0.0.0.0"),
    "SFMGNET_PORT": ("8123", "port", 8123),
    "SFMGNET_MODEL": ("models/sfmgnet-fast.onnx", "model", Path("models/sfmgnet-fast.onnx")),
    "SFMGNET_MAX_AGENTS": ("7", "max_agents", 7),
    "SFMGNET_MAX_BODY_BYTES": ("5000", "max_body_bytes", 5000),
    "SFMGNET_MAX_HISTORY_POINTS": ("50", "max_history_points", 50),
    "SFMGNET_MAX_DESTINATIONS": ("4", "max_destinations", 4),
    "SFMGNET_MAX_OBSTACLES": ("9", "max_obstacles", 9),
    "SFMGNET_MAX_REQUEST_WORK": ("600", "max_request_work", 600),
    "SFMGNET_MAX_EVENT_STREAMS": ("5", "max_event_streams", 5),
    "SFMGNET_MAX_EVENT_STREAMS_PER_KEY": ("2", "max_event_streams_per_key", 2),
    "SFMGNET_SESSION_TTL_S": ("12.5", "session_ttl_s", 12.5),
    "SFMGNET_MAX_SESSIONS": ("3", "max_sessions", 3),
    "SFMGNET_API_KEYS": ("k1, k2", "api_keys", ("k1", "k2")),
    "SFMGNET_ORT_THREADS": ("2", "ort_threads", 2),
    "SFMGNET_SESSION_STORE": ("redis://127.0.0.1:1/0", "session_store", "redis://127.0.0.1:1/0"),
    "SFMGNET_GRPC_PORT": ("50099", "grpc_port", 50099),
    "SFMGNET_GRPC_HOST": ("0.0.0.0", "grpc_host", "0.0.0.0"),
    "SFMGNET_ENGINE_CPU": ("none", "engine_cpu", None),
    "SFMGNET_BULK_ON_ENGINE_CPU": ("true", "bulk_on_engine_cpu", True),
    "SFMGNET_MALLOC_MMAP_THRESHOLD_MIB": ("16", "malloc_mmap_threshold_mib", 16),
}
#: Values of other settings a variable needs beside it to be valid.
BESIDE = {"SFMGNET_WORKERS": {"SFMGNET_SESSION_STORE": "redis://127.0.0.1:1/0"}}


@pytest.fixture
def environment() -> Iterator[dict[str, str]]:
    """os.environ without any SFMGNET_* setting, restored after."""
    saved = dict(os.environ)
    for name in ENV_NAMES:
        os.environ.pop(name, None)
    yield os.environ  # type: ignore[misc]
    os.environ.clear()
    os.environ.update(saved)


def serve_settings(*argv: str):
    """The settings ``sfmgnet serve`` would run with these arguments."""
    return resolve_settings(*given_settings(build_parser().parse_args(["serve", *argv])))


def test_every_variable_is_in_the_table_and_in_the_docs():
    assert set(VALUES) | {"SFMGNET_API_KEYS_FILE", "SFMGNET_WORKERS"} == set(ENV_NAMES)
    documented = re.findall(r"^\| `(SFMGNET_[A-Z0-9_]+)` \|", Path("docs/service.md").read_text(),
                            re.MULTILINE)
    assert sorted(documented) == sorted(ENV_NAMES)


@pytest.mark.parametrize("name", sorted(VALUES))
def test_each_variable_takes_effect_under_serve_without_flags(environment, name):
    text, setting, expected = VALUES[name]
    environment[name] = text
    assert getattr(serve_settings(), setting) == expected


def test_the_keys_file_and_workers_variables_take_effect(environment, tmp_path):
    keys = tmp_path / "keys"
    keys.write_text("from-file  # a comment\n")
    environment.update(SFMGNET_API_KEYS_FILE=str(keys), SFMGNET_API_KEYS="inline",
                       SFMGNET_WORKERS="2", **BESIDE["SFMGNET_WORKERS"])
    settings = serve_settings()
    assert settings.api_keys == ("inline", "from-file") and settings.workers == 2


def test_a_flag_wins_only_when_given(environment):
    environment.update(SFMGNET_GRPC_PORT="50099", SFMGNET_SESSION_STORE="redis://h:1/0",
                       SFMGNET_MODEL="models/sfmgnet-fast.onnx")
    untouched = serve_settings("--port", "8001")
    assert (untouched.grpc_port, untouched.session_store, untouched.model) == (
        50099, "redis://h:1/0", Path("models/sfmgnet-fast.onnx"))
    flagged = serve_settings("--grpc-port", "50100", "--model", "models/sfmgnet.onnx")
    assert flagged.grpc_port == 50100 and flagged.model == Path("models/sfmgnet.onnx")


def test_only_the_documented_names_are_read(environment):
    environment.update(MODEL_PATH="models/sfmgnet-fast.onnx", GRPC_PORT="50099",
                       model_path="models/sfmgnet-fast.onnx")
    settings = serve_settings()
    assert settings.model == Path("models/sfmgnet.onnx") and settings.grpc_port is None


@pytest.mark.parametrize(("name", "value", "reason"), [
    ("SFMGNET_SESSION_STORE", "bogus", "'memory' or a Redis URL"),
    ("SFMGNET_GRPC_PORT", "99999999", "less than or equal to 65535"),
    ("SFMGNET_MODEL", "models/none.onnx", "no such file: models/none.onnx"),
    ("SFMGNET_MAX_AGENTS", "0", "greater than or equal to 1"),
    ("SFMGNET_ENGINE_CPU", "4096", "4096; this process runs on CPUs"),
    ("SFMGNET_BULK_ON_ENGINE_CPU", "sometimes", "valid boolean"),
    ("SFMGNET_API_KEYS_FILE", "/nonexistent/keys", "No such file"),
    ("SFMGNET_WORKERS", "2", "the in-memory session store lives in one process"),
])
def test_an_invalid_variable_stops_the_start_naming_it(environment, capsys, name, value,
                                                       reason):
    environment[name] = value
    if name == "SFMGNET_ENGINE_CPU" and allowed_cpus() is None:
        pytest.skip("where the OS cannot pin threads any CPU number is taken as none")
    with pytest.raises(SettingsError, match=f"^{name}: .*{re.escape(reason)}"):
        resolve_settings()
    assert main(["serve"]) == 1
    assert f"{name}: " in capsys.readouterr().err


def test_a_flag_given_is_named_by_the_flag(environment, capsys):
    environment["SFMGNET_GRPC_PORT"] = "99999999"  # the flag replaces it: no error of its own
    assert main(["serve", "--grpc-port", "0", "--session-store", "nowhere"]) == 1
    err = capsys.readouterr().err
    assert "--grpc-port: Input should be greater than or equal to 1" in err
    assert "--session-store: 'nowhere'" in err and "SFMGNET_GRPC_PORT" not in err
