"""``sfmgnet export``: the ONNX graph, its parity checks and its model card."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    DATA_ROOT_HELP,
    CommandError,
    data_root_of,
    positive_float,
    positive_int,
)
from sfmgnet.contract import DEFAULT_GOAL_SOURCE, GOAL_SOURCES
from sfmgnet.model_card import SHIPPED_MODEL

logger = logging.getLogger("sfmgnet")


def cmd_export(args: argparse.Namespace) -> None:
    """Export the whole rollout to ONNX, check parity against torch, write the model card
    (model_export/card.py)."""
    try:
        from model_export.card import ParityCheck, export_with_card
    except ImportError as error:
        raise CommandError(f"export needs the 'train' extra ({error.name} is missing)") from error
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.windows import scene_windows

    if not args.model.is_file():
        raise CommandError(f"--model: no such file: {args.model}")
    if args.out.suffix != ".onnx":
        raise CommandError(f"--out: {args.out} must end in .onnx (its card is the .json beside)")
    real = None
    if args.parity_scene != "none":
        try:
            real = (args.parity_scene,
                    scene_windows(load_scene(data_root_of(args), args.parity_scene)))
        except SceneUnavailableError as error:
            raise CommandError(f"--parity-scene: {error}") from error
    try:
        card, card_path = export_with_card(
            args.model, args.out, args.evaluate_every, args.goal_source,
            ParityCheck(args.parity_scenes, args.seed, real), args.compile_buckets)
    except (ValueError, RuntimeError, FileNotFoundError) as error:
        raise CommandError(str(error)) from error
    print(f"wrote {args.out} ({card.nodes} nodes) and {card_path}")
    for name, row in card.parity.items():
        print(f"parity {name}: {row['scenes']} scenes, max |engine - torch| positions "
              f"{row['positions_m']:.2e} m, forces {row['forces_mps2']:.2e} m/s²")
    worst = max(max(p["positions_m"], p["noise_sums_m2"]) for p in card.parity.values())
    if worst > args.tolerance:
        raise CommandError(f"parity: largest difference {worst:.2e} exceeds --tolerance "
                           f"{args.tolerance:.0e}")
    # ONNX Runtime computes what torch does to rounding; the compiled code rounds otherwise,
    # and where a force is discontinuous (the nearest obstacle point jumps from one segment to
    # another) a rounding difference is a finite jump of that force for one evaluation.
    for name, row in card.parity.items():
        bound = args.force_tolerance if name.endswith("_compiled") else args.tolerance
        if row["forces_mps2"] > bound:
            raise CommandError(f"parity {name}: forces differ by {row['forces_mps2']:.2e} "
                               f"m/s², more than {bound:.0e}")


def agent_counts(text: str) -> tuple[int, ...]:
    """``8,16,32``: positive agent counts."""
    try:
        counts = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: comma-separated agent counts") from None
    if not counts or min(counts) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: each agent count at least 1")
    return counts


def register(commands: Any) -> None:
    """Add this module's subcommands to ``commands`` (argparse subparsers)."""
    export = commands.add_parser(
        "export", help="export the whole rollout to ONNX with its model card",
        description="One ONNX graph (features, modules, recombination, 48 integration steps) "
                    "from the torch weights, checked against torch on random scenes and every "
                    "window of a real scene; the card (.json beside the .onnx) records hashes, "
                    "the input contract and the parity.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    export.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    export.add_argument("--out", type=Path, default=SHIPPED_MODEL)
    export.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    export.add_argument("--parity-scenes", type=positive_int, default=1000,
                        help="random scenes for the parity check")
    export.add_argument("--parity-scene", default="eth",
                        help="real scene whose every window is checked too ('none' to skip)")
    export.add_argument("--goal-source", choices=GOAL_SOURCES, default=None,
                        help="goal direction used for the real-scene parity and named in the "
                             "card, which the service then uses (default: the training "
                             f"card's, else {DEFAULT_GOAL_SOURCE})")
    export.add_argument("--tolerance", type=positive_float, default=1e-4,
                        help="largest allowed |engine - torch| of positions [m] and noise "
                             "sums [m²], and of ONNX Runtime's forces [m/s²]")
    export.add_argument("--force-tolerance", type=positive_float, default=1e-2,
                        help="largest allowed |compiled - torch| of the forces [m/s²]: a "
                             "force jumps where the nearest obstacle point does, and the "
                             "compiled code's rounding differs there")
    export.add_argument("--seed", type=int, default=0)
    export.add_argument("--compile-buckets", type=agent_counts, default=(),
                        help="also compile the graph (IREE, generic x86-64) into fixed-shape "
                             "buckets of these agent counts, e.g. 8,16,24,32: the engine's "
                             "latency path for one scene (default: none)")
    export.add_argument("--evaluate-every", type=int, choices=(1, 2, 4), default=1,
                        help="internal 0.1 s steps per network evaluation: 1 as trained; 4 "
                             "once per 0.4 s output step with the accelerations held, about "
                             "4x faster and a little less accurate (docs/benchmarks.md)")
    export.set_defaults(handler=cmd_export)
