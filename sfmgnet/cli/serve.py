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


#: The ``serve`` flag of each setting it sets (service/core/settings.py).
SERVE_FLAGS = {"model_path": "--model", "api_keys_file": "--api-keys-file",
               "workers": "--workers", "grpc_port": "--grpc-port",
               "session_store": "--session-store", "engine_cpu": "--engine-cpu",
               "grpc_host": "--host"}


def settings_error(error: Any) -> CommandError:
    """A pydantic ValidationError of the service settings, in terms of ``serve``'s flags."""
    lines = []
    for item in error.errors():
        message = str(item.get("msg", "invalid")).removeprefix("Value error, ")
        field = str(item["loc"][0]) if item.get("loc") else message.split(":", 1)[0]
        flag = SERVE_FLAGS.get(field, field)
        lines.append(f"{flag}: {message.removeprefix(field + ': ')}")
    return CommandError("; ".join(lines))


def engine_cpu_of(option: str) -> int | None:
    """``--engine-cpu`` of one serving process (:func:`service.core.settings.parse_engine_cpu`).

    Raises:
        CommandError: not 'auto', 'none' or one of this process's CPUs leaving another free.
    """
    from service.core.settings import parse_engine_cpu

    try:
        return parse_engine_cpu(option)
    except ValueError as error:
        raise CommandError(f"--engine-cpu: {error}") from None


def cmd_serve(args: argparse.Namespace) -> None:
    """Serve the exported model over HTTP (the only place the library starts the service)."""
    from pydantic import ValidationError

    from service.core.settings import Settings
    from service.server import run

    if not args.model.is_file():
        raise CommandError(f"--model: no such file: {args.model} (run `sfmgnet export`)")
    try:  # the flags win over SFMGNET_* (the settings check them all)
        settings = Settings(model_path=args.model, api_keys_file=args.api_keys_file,
                            workers=args.workers, session_store=args.session_store,
                            grpc_port=args.grpc_port, grpc_host=args.host,
                            engine_cpu=args.engine_cpu)
    except ValidationError as error:
        raise settings_error(error) from None
    run(settings, args.host, args.port)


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
                    "prediction, model card, health, Prometheus metrics. Auth: set "
                    "SFMGNET_API_KEYS or --api-keys-file.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--model", type=Path, default=Path("models/sfmgnet.onnx"))
    serve.add_argument("--api-keys-file", type=Path, default=None,
                       help="bearer tokens, one per line")
    serve.add_argument("--workers", type=int, default=1,
                       help="worker processes (more than 1 needs the Redis session store)")
    serve.add_argument("--grpc-port", type=int, default=None,
                       help="also serve gRPC (sfmgnet.v1.Predictor, health, reflection) here")
    serve.add_argument("--session-store", default="memory",
                       help="'memory' (one process) or a Redis URL shared by every worker and "
                            "replica, e.g. redis://127.0.0.1:6379/0")
    serve.add_argument("--engine-cpu", default="auto",
                       help="run the engine's worker thread on this CPU and the event loop on "
                            "the others: 'auto' (the last CPU, with one worker on two or more "
                            "CPUs), 'none', or a CPU number")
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
