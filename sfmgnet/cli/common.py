"""What every subcommand shares: the user-facing error and the argument types."""

from __future__ import annotations

import argparse
from pathlib import Path

DATA_ROOT_HELP = "OpenTraj-layout data root (default: $SFMGNET_DATA)"


class CommandError(Exception):
    """A user-facing failure: printed as one line, exit status 1, no traceback."""


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def non_negative_float(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def frame_range(text: str) -> tuple[int, int]:
    try:
        first, last = (int(part) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FIRST:LAST frame numbers, got {text!r}"
                                         ) from None
    if last < first:
        raise argparse.ArgumentTypeError(f"last frame {last} is before first frame {first}")
    return first, last


def name_list(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def data_root_of(args: argparse.Namespace) -> Path:
    from sfmgnet.data import resolve_data_root

    try:
        return resolve_data_root(args.data_root)
    except FileNotFoundError as error:
        if args.data_root is None and "none given" in str(error):
            raise CommandError("no data root: pass --data-root DIR or set SFMGNET_DATA"
                               ) from error
        raise CommandError(with_flags(str(error), {"data_root": "--data-root"})) from error


def with_flags(message: str, flags: dict[str, str]) -> str:
    """A library error (which names the parameter at fault first, ``name: reason``) in terms
    of the command's flags."""
    for parameter, flag in flags.items():
        if message.startswith(parameter + ":"):
            return flag + message[len(parameter):]
    return message


def add_calibration_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """--model, --scenes, --data-root and --cards of a command that fits ``what`` of a model on
    its training scenes (calibrate-modes, calibrate-spread)."""
    parser.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"),
                        help="SFMGNet weights")
    parser.add_argument("--scenes", type=name_list, default=None,
                        help="real scenes to fit on (default: the model's training scenes)")
    parser.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    parser.add_argument("--cards", type=lambda t: [Path(p) for p in name_list(t)],
                        default=None, help="comma-separated model cards (.json beside an "
                        f".onnx exported from --model) to write {what} into")


def write_into_cards(card_paths: list[Path] | None, **fields: object) -> None:
    """Put ``fields`` into exported graphs' cards (what `sfmgnet export` writes from the files
    beside the weights), without exporting the graphs again; prints each one updated."""
    import dataclasses

    from sfmgnet.model_card import ModelCard, ModelCardError

    for card_path in card_paths or []:
        try:
            card = ModelCard.read(card_path)
        except ModelCardError as error:
            raise CommandError(f"--cards: {error}") from error
        dataclasses.replace(card, **fields).write(card_path)  # type: ignore[arg-type]
        print(f"updated {card_path}")


def add_ray_arguments(parser: argparse.ArgumentParser) -> None:
    """``--ray``, ``--ray-workers`` and ``--ray-block-entries`` (evaluate and score)."""
    from sfmgnet.evaluate.ray_predictions import DEFAULT_BLOCK_ENTRIES

    parser.add_argument("--ray", metavar="ADDRESS", default=None,
                        help="predict on a Ray cluster (Ray Data, the [scale] extra): 'local' "
                             "starts one on this machine, else a cluster's address "
                             "(host:6379, ray://host:10001, auto); results identical to the "
                             "single process's")
    parser.add_argument("--ray-workers", type=positive_int, default=None,
                        help="actors (one CPU each; default: every CPU of the cluster)")
    parser.add_argument("--ray-block-entries", type=positive_int,
                        default=DEFAULT_BLOCK_ENTRIES,
                        help="start frames per Ray Data block")
