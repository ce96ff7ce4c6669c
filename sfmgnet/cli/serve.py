"""``sfmgnet serve``, ``replay`` and ``openapi``: the service (the only place the library
starts it), a recording streamed into it, its schema."""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    DATA_ROOT_HELP,
    CommandError,
    data_root_of,
    frame_range,
    non_negative_float,
)

logger = logging.getLogger("sfmgnet")


#: The flags of ``serve``: flag → (setting it gives, argparse type, help). Each defaults to
#: "not given": the setting then comes from its SFMGNET_* variable, else its default
#: (service/core/settings.py).
SERVE_FLAGS: dict[str, tuple[str, Any, str]] = {
    "--host": ("host", str, "address to listen on (gRPC too, unless SFMGNET_GRPC_HOST)"),
    "--port": ("port", int, "HTTP port"),
    "--model": ("model", Path, "the exported graph (its card beside it)"),
    "--api-keys-file": ("api_keys_file", Path, "bearer tokens, one per line"),
    "--workers": ("workers", int, "worker processes (more than 1 needs the Redis session "
                                  "store)"),
    "--grpc-port": ("grpc_port", int, "also serve gRPC (sfmgnet.v1.Predictor, health, "
                                      "reflection) here"),
    "--session-store": ("session_store", str, "'memory' (one process) or a Redis URL shared by "
                                              "every worker and replica, e.g. "
                                              "redis://127.0.0.1:6379/0"),
    "--engine-cpu": ("engine_cpu", str, "run the engine's latency lane on this CPU and the "
                                        "event loop on the others: 'auto' (the last CPU, with "
                                        "one worker on two or more CPUs), 'none', or a CPU "
                                        "number"),
}


class SettingsHelp(argparse.HelpFormatter):
    """``serve --help``: each flag with its variable and default, read from the settings when
    the help is shown (building the parser imports nothing of the service)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = super()._get_help_string(action)
        try:
            from service.core.settings import Settings, env_name
        except ImportError:  # an install without the serve extra
            return text
        field = Settings.model_fields.get(action.dest)
        if field is None or not text:
            return text
        return f"{text} (default: ${env_name(action.dest)}, else {field.default})"


def given_settings(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, str]]:
    """The settings typed on the command line (setting → value) and the flag of each."""
    given, flags = {}, {}
    for flag, (setting, _, _) in SERVE_FLAGS.items():
        value = getattr(args, setting)
        if value is not None:
            given[setting], flags[setting] = value, flag
    return given, flags


def cmd_serve(args: argparse.Namespace) -> None:
    """Serve the exported model over HTTP (the only place the library starts the service)."""
    from service.core.settings import SettingsError, resolve_settings
    from service.server import run

    try:  # what was typed wins over SFMGNET_*, which win over the defaults
        settings = resolve_settings(*given_settings(args))
    except SettingsError as error:
        raise CommandError(str(error).replace("\n", "; ")) from None
    run(settings)


def cmd_openapi(args: argparse.Namespace) -> None:
    """Write the app's OpenAPI schema (the committed openapi.yaml)."""
    import yaml

    from service.api.app import create_app

    schema = create_app().openapi()
    args.out.write_text(yaml.safe_dump(schema, sort_keys=False, allow_unicode=True))
    print(f"wrote {args.out}")


def cmd_replay(args: argparse.Namespace) -> None:
    """Stream a real scene into a service session and score its predictions."""
    import json

    import httpx

    from clients.http_client import SFMGNetAPIError, SFMGNetClient
    from clients.replay import plot_replay, recording_frames, replay
    from sfmgnet.data import SceneUnavailableError, load_scene

    try:
        recording = load_scene(data_root_of(args), args.scene).recording(args.recording)
    except (SceneUnavailableError, KeyError) as error:
        raise CommandError(str(error).strip("'\"")) from error
    logging.getLogger("httpx").setLevel(logging.WARNING)  # not one line per snapshot
    first, last = args.frames if args.frames else (None, None)
    frames = recording_frames(recording, first, last, frame_id=f"{args.scene}_world")
    if not frames:
        raise CommandError("--frames: no annotated frame in that range")
    session_id = args.session_id or f"replay-{args.scene}-{int(time.time())}"
    with SFMGNetClient(args.url, api_key=args.api_key, timeout_s=30.0) as client:
        try:
            result = replay(client, frames, session_id, args.speed)
            client.delete_session(session_id)
        except SFMGNetAPIError as error:
            raise CommandError(f"server refused: {error}") from error
        except httpx.TransportError as error:
            raise CommandError(f"--url {args.url}: {error}") from error
    summary = result.summary()
    print(f"replayed {len(frames)} frames of {args.scene} in {summary['seconds']:.1f} s: "
          f"{summary['predictions']} predictions, {summary['scored']} scored")
    if summary["scored"]:
        print(f"ADE {summary['ade']:.3f} m, FDE {summary['fde']:.3f} m")
    if args.out:
        try:
            print(f"wrote {plot_replay(frames, result, args.out)}")
        except ImportError:
            logger.warning("matplotlib is missing (the 'plot' extra): no plot")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")


def register(commands: Any) -> None:
    """Add this module's subcommands to ``commands`` (argparse subparsers)."""
    serve = commands.add_parser(
        "serve", help="serve the exported model over HTTP (Swagger UI at /docs)",
        description="The REST service: sessions with IMM goal state, stateless and batch "
                    "prediction, model card, health, Prometheus metrics. Every setting is an "
                    "SFMGNET_* variable (docs/service.md); a flag given wins over it. Auth: "
                    "set SFMGNET_API_KEYS or --api-keys-file.",
        formatter_class=SettingsHelp,
    )
    for flag, (setting, kind, text) in SERVE_FLAGS.items():
        serve.add_argument(flag, dest=setting, type=kind, default=None, help=text)
    serve.set_defaults(handler=cmd_serve)

    replay_cmd = commands.add_parser(
        "replay", help="stream a real scene into a running service and score it",
        description="Sends every annotated frame of a recording as a snapshot of one session "
                    "(real time, or --speed N times it; 0: as fast as possible), then prints "
                    "ADE/FDE of the predictions made with 8 frames seen and 12 to come.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    replay_cmd.add_argument("--scene", default="eth")
    replay_cmd.add_argument("--recording", default=None)
    replay_cmd.add_argument("--frames", type=frame_range, default=None,
                            help="FIRST:LAST frames (default: the whole recording)")
    replay_cmd.add_argument("--url", default="http://127.0.0.1:8000")
    replay_cmd.add_argument("--api-key", default=None)
    replay_cmd.add_argument("--speed", type=non_negative_float, default=1.0)
    replay_cmd.add_argument("--session-id", default=None)
    replay_cmd.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    replay_cmd.add_argument("--out", type=Path, default=Path("replay.png"))
    replay_cmd.add_argument("--json", type=Path, default=None)
    replay_cmd.set_defaults(handler=cmd_replay)

    openapi = commands.add_parser("openapi", help="write the service's OpenAPI schema",
                                  formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    openapi.add_argument("--out", type=Path, default=Path("openapi.yaml"))
    openapi.set_defaults(handler=cmd_openapi)
