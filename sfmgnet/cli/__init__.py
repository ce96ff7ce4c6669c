"""The ``sfmgnet`` command: one module per family of subcommands, each defining its arguments
beside the code that reads them. Each subcommand imports what it needs when it runs, so
``--help`` works in a serving install without torch."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from sfmgnet import __version__
from sfmgnet.cli import (
    conditional,
    evaluate,
    export,
    figures,
    modes,
    replay,
    score,
    serve,
    simulate,
    spread,
    train,
)
from sfmgnet.cli.common import CommandError

__all__ = ["CommandError", "build_parser", "main"]
#: The subcommand modules, in the order ``--help`` lists them.
FAMILIES = (simulate, evaluate, score, conditional, train, modes, spread, export, serve, replay,
            figures)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sfmgnet",
        description="SFMGNet: pedestrian trajectory prediction with a social force model with "
                    "groups approximated by a modular neural network.",
    )
    parser.add_argument("--version", action="version", version=f"sfmgnet {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for family in FAMILIES:
        family.register(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    handler: Callable[[argparse.Namespace], None] = args.handler
    try:
        handler(args)
    except CommandError as error:
        print(f"sfmgnet {args.command}: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
