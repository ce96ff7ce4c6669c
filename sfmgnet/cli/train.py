"""``sfmgnet train``: the staged synthetic training (this module) and, with
``--real-scenes``, the real-data model (sfmgnet/cli/train_real.py)."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    CommandError,
    data_root_of,
    name_list,
    non_negative_float,
    positive_float,
    positive_int,
    with_flags,
)
from sfmgnet.cli.train_real import add_real_arguments, cmd_train_real

logger = logging.getLogger("sfmgnet")


def cmd_train(args: argparse.Namespace) -> None:
    """Staged training of SFMGNet on a synthetic crowd, or (``--real-scenes``) the calibrated
    model on real tracks."""
    if args.real_scenes is not None:
        return cmd_train_real(args, data_root_of(args))
    try:
        from tqdm import tqdm

        from sfmgnet.train.run import train_model
        from sfmgnet.train.staged import TrainConfig
    except ImportError as error:
        raise CommandError(f"train needs the 'train' extra ({error.name} is missing)") from error
    if not Path(args.data).is_file():
        raise CommandError(f"--data: no such file: {args.data} (make one with `sfmgnet "
                           "simulate`)")
    from sfmgnet.train.staged import STAGES

    args.stages = args.stages or list(STAGES)
    if unknown := [s for s in args.stages if s not in STAGES]:
        raise CommandError(f"--stages: unknown {', '.join(unknown)}; stages: "
                           f"{', '.join(STAGES)}")
    if args.init is not None and not args.init.is_file():
        raise CommandError(f"--init: no such file: {args.init}")
    config = TrainConfig(batch_size=args.batch_size, max_epochs=args.max_epochs,
                         seed=args.seed, max_train_samples=args.max_train_samples,
                         annotation_noise_m=args.annotation_noise,
                         recombination_lr=args.recombination_lr, stages=tuple(args.stages))
    checkpoint = args.checkpoint
    if checkpoint.exists() and not args.resume:
        checkpoint.unlink()
    checkpoint.parent.mkdir(parents=True, exist_ok=True)

    def progress(batches: Sequence[int]) -> object:
        return tqdm(batches, unit="batch", leave=False, disable=args.quiet)

    try:
        card = train_model(args.data, args.out, config, checkpoint, progress, args.init)
    except ValueError as error:
        raise CommandError(with_flags(str(error), {"init": "--init"})) from error
    print(f"wrote {args.out}/sfmgnet.pt ({card['parameters']} parameters) and its card")
    print("| module | epochs | dev MSE | test MSE | paper's test MSE |")
    print("|---|---|---|---|---|")
    for stage, row in card["stages"].items():
        print(f"| {stage} | {row['epochs']} | {row['dev_mse']:.4f} | {row['test_mse']:.4f} | "
              f"{row['paper_test_mse']:.4f} |")
    print(f"time: {card['seconds']['total']:.0f} s")


def register(commands: Any) -> None:
    """Add this module's subcommands to ``commands`` (argparse subparsers)."""
    train = commands.add_parser(
        "train", help="train SFMGNet on a synthetic crowd (staged)",
        description="Each module alone against its simulator force (Adam 1e-3, batch 16), "
                    "then the recombination against the total acceleration (Adam 1e-3; the "
                    "paper's 0.1 leaves it dead); epochs chosen on the dev split. Resumable "
                    "with --resume.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    train.add_argument("--data", type=Path, default=Path("data/synthetic.npz"),
                       help="synthetic crowd file")
    train.add_argument("--out", type=Path, default=Path("models"),
                       help="folder for sfmgnet.pt and its card")
    train.add_argument("--checkpoint", type=Path, default=Path("runs/train.ckpt"),
                       help="checkpoint written after every epoch")
    train.add_argument("--resume", action="store_true",
                       help="continue from --checkpoint; with --loso, score the fold models "
                            "already in --out that were trained exactly as asked (same "
                            "windows, start weights, settings and seed) instead of training "
                            "them again: a run cut short, or seeds added")
    train.add_argument("--batch-size", type=positive_int, default=16)
    train.add_argument("--max-epochs", type=positive_int, default=6,
                       help="upper bound per stage (early stopping on dev)")
    train.add_argument("--max-train-samples", type=positive_int, default=200_000)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--annotation-noise", type=non_negative_float, default=None,
                       help="make windows as at inference: 0.4 s samples with this position "
                            "noise std [m], interpolated to 0.1 s (default: the simulator's "
                            "exact 0.1 s positions)")
    train.add_argument("--recombination-lr", type=positive_float, default=1e-3,
                       help="Adam learning rate of the recombination (the paper: 0.1)")
    train.add_argument("--stages", type=name_list, default=None,
                       help="stages to train, in order (default: every module, then the "
                            "recombination)")
    train.add_argument("--init", type=Path, default=None,
                       help="start from these weights; the --stages are re-initialised "
                            "(with --real-scenes: the synthetic-trained weights whose modules "
                            "the calibrated model starts from)")
    train.add_argument("--quiet", action="store_true", help="no progress bars")
    add_real_arguments(train)
    train.set_defaults(handler=cmd_train)
