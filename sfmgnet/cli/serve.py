"""``sfmgnet serve`` and ``openapi``: the service (the only place the library starts it) and
its schema."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import CommandError

#: The ``serve`` flag of each setting it sets (service/settings.py).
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
    """``--engine-cpu`` of one serving process (:func:`service.settings.parse_engine_cpu`).

    Raises:
        CommandError: not 'auto', 'none' or one of this process's CPUs leaving another free.
    """
    from service.settings import parse_engine_cpu

    try:
        return parse_engine_cpu(option)
    except ValueError as error:
        raise CommandError(f"--engine-cpu: {error}") from None


def cmd_serve(args: argparse.Namespace) -> None:
    """Serve the exported model over HTTP (the only place the library starts the service)."""
    from pydantic import ValidationError

    from service.server import run
    from service.settings import Settings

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

    from service.app import create_app

    schema = create_app().openapi()
    args.out.write_text(yaml.safe_dump(schema, sort_keys=False, allow_unicode=True))
    print(f"wrote {args.out}")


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

    openapi = commands.add_parser("openapi", help="write the service's OpenAPI schema",
                                  formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    openapi.add_argument("--out", type=Path, default=Path("openapi.yaml"))
    openapi.set_defaults(handler=cmd_openapi)
