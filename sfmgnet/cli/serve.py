"""``sfmgnet serve`` and ``openapi``: the service (the only place the library starts it) and
its schema."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import CommandError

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

    openapi = commands.add_parser("openapi", help="write the service's OpenAPI schema",
                                  formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    openapi.add_argument("--out", type=Path, default=Path("openapi.yaml"))
    openapi.set_defaults(handler=cmd_openapi)
