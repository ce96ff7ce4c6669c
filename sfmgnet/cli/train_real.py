"""``sfmgnet train --real-scenes``: the calibrated model on real tracks, and ``--loso``, the
leave-one-scene-out table. Its arguments are defined here, beside the code that reads them;
sfmgnet/cli/train.py adds them to the ``train`` subcommand."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    CommandError,
    name_list,
    non_negative_float,
    positive_float,
    positive_int,
)

logger = logging.getLogger("sfmgnet")


def add_real_arguments(train: argparse.ArgumentParser) -> None:
    """The real-data options of ``sfmgnet train``."""
    real = train.add_argument_group(
        "real scenes", "train the calibrated model end to end through the rollout on real "
        "recordings (instead of the staged synthetic training)")
    real.add_argument("--real-scenes", type=name_list, default=None,
                      help="train on these real scenes, e.g. eth,zara01,univ")
    real.add_argument("--loso", action="store_true",
                      help="leave one scene out: for each of --real-scenes, train on the "
                           "others and evaluate on it; print the table (writes no shipped "
                           "weights; the fold models go under --out/<scene>/, runs/loso/ "
                           "unless --out is given)")
    real.add_argument("--data-root", type=Path, default=None,
                      help="OpenTraj-layout data root (default: $SFMGNET_DATA)")
    real.add_argument("--steps", type=positive_int, default=500, help="optimiser steps")
    real.add_argument("--lr", type=positive_float, default=3e-3, help="Adam learning rate")
    real.add_argument("--fde-weight", type=non_negative_float, default=0.5,
                      help="loss = ADE + this × FDE")
    real.add_argument("--entries-per-scene", type=positive_int, default=12,
                      help="scene entries (start frames) from each training scene per step")
    real.add_argument("--validate-every", type=positive_int, default=100)
    real.add_argument("--force-tolerance", type=non_negative_float, default=0.005,
                      help="switch a force off only where that lowers the validation loss by "
                           "more than this share")
    real.add_argument("--learn-modules", action="store_true",
                      help="also train net2-net4's own weights (default: their strengths)")
    real.add_argument("--no-augment", action="store_true",
                      help="no random rotation and mirroring")
    real.add_argument("--noise-augment", type=non_negative_float, default=0.08,
                      help="largest std of noise added to a training entry's observed "
                           "annotations [m] (each entry draws its std from 0 to this)")
    real.add_argument("--known-future-share", type=non_negative_float,
                      default=0.5,
                      help="share of the training entries in which a random half of the "
                           "targets move along their true futures (teacher-forced "
                           "neighbours, as a robot's plan makes them)")
    real.add_argument("--collision-weight", type=non_negative_float,
                      default=10.0,
                      help="weight of the collision penalty (predicted pairs closer than "
                           "0.2 m, or than the truth came) in the loss")
    real.add_argument("--comfort-distance", type=positive_float,
                      default=0.5,
                      help="the collision penalty's cap on a pair whose true futures are "
                           "known: predicted closer than min(their true smallest separation, "
                           "this) pays the shortfall [m]")
    real.add_argument("--synthetic-model", type=Path, default=Path("models/sfmgnet-synthetic.pt"),
                      help="the paper's synthetic-trained weights: the --loso table's "
                           "sfmgnet-synthetic column, and the start when --init is not given")
    real.add_argument("--seeds", type=name_list, default=None,
                      help="--loso: train each fold with each of these seeds (comma-separated "
                           "integers; default: --seed); the tables give mean ± sd over them")
    real.add_argument("--jobs", type=positive_int, default=1,
                      help="--loso: (fold, seed) trainings at once, each in its own process on "
                           "one torch thread (the results do not depend on it)")
    real.add_argument("--json", type=Path, default=None, help="write the --loso results here")


def cmd_train_real(args: argparse.Namespace, data_root: Path) -> None:
    """Train the calibrated model on ``args.real_scenes`` (or run ``--loso``)."""
    from sfmgnet.cli.conditional import format_speed_table
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.harness import (
        format_collision_table,
        format_table,
        format_trajnet_collision_table,
    )
    from sfmgnet.evaluate.windows import scene_windows
    from sfmgnet.train.calibrate import train_real_model, write_real_model
    from sfmgnet.train.loso import leave_one_scene_out
    from sfmgnet.train.real import RealTrainConfig

    # The recipe starts from the synthetic-trained modules: the paper's physics as the prior.
    init = args.init if args.init is not None else args.synthetic_model
    if not init.is_file():
        raise CommandError(f"--init: no such file: {init}")
    scenes = {}
    for name in args.real_scenes:
        try:
            scenes[name] = scene_windows(load_scene(data_root, name))
        except SceneUnavailableError as error:
            raise CommandError(f"--real-scenes: {error}") from error
    config = RealTrainConfig(steps=args.steps, entries_per_scene=args.entries_per_scene,
                             lr=args.lr, fde_weight=args.fde_weight,
                             validate_every=args.validate_every,
                             learn_modules=args.learn_modules, augment=not args.no_augment,
                             noise_augment_m=args.noise_augment,
                             force_tolerance=args.force_tolerance,
                             known_future_share=args.known_future_share,
                             collision_weight=args.collision_weight,
                             comfort_m=args.comfort_distance, seed=args.seed)

    def progress(entry: dict[str, Any]) -> None:
        if not args.quiet:
            print(f"step {entry['step']}: train loss {entry['train_loss']:.4f}, validation "
                  f"{entry['validation_loss']:.4f}", flush=True)

    # The fold models are runs, not shipped weights: --out's default (models) is not theirs.
    out = Path("runs/loso") if args.loso and args.out == Path("models") else args.out
    try:
        seeds = [int(seed) for seed in args.seeds] if args.seeds else [args.seed]
    except ValueError as error:
        raise CommandError(f"--seeds: not a comma-separated list of integers: {error}") from error
    try:
        if args.loso:
            results = leave_one_scene_out(scenes, init, config, seeds,
                                          _loso_baselines(args), out, progress, args.jobs,
                                          args.resume)
        else:
            result, source, losses = train_real_model(scenes, init, config, progress)
            card = write_real_model(result, source, losses, scenes, init, config, args.out)
    except ValueError as error:
        raise CommandError(str(error)) from error
    if not args.loso:
        print(f"wrote {args.out}/sfmgnet.pt ({card['parameters']} parameters) and its card; "
              f"goal source {source}, best step {card['best_step']}, {card['seconds']:.0f} s")
        print("learned constants: " + ", ".join(f"{k} {v:.3f}"
                                                for k, v in card["constants"].items()))
        return
    print("LEAVE-ONE-SCENE-OUT: each scene scored by models trained on the others only "
          f"(seeds {', '.join(map(str, seeds))}: mean ± sd over them)")
    print("ADE/FDE [m], 8 observed / 12 predicted steps of 0.4 s")
    print(format_table(results))
    print()
    print("near-collision rate [% of future steps with two pedestrians closer than 0.1 m]")
    print(format_collision_table(results))
    print()
    print("Trajnet++ Col-I / Col-II [% of targets]; ground truth's Col-I: " + ", ".join(
        f"{scene} {truth['col1']:.2f}" for scene, truth in results["ground_truth"].items()))
    print(format_trajnet_collision_table(results))
    print()
    print("ADE [m] by the target's observed mean speed (standing < 0.1 m/s)")
    print(format_speed_table(results))
    for scene, fold in results["folds"].items():
        for seed, run in fold.items():
            print(f"fold {scene} {seed}: trained on {', '.join(run['training_scenes'])}, goal "
                  f"source {run['goal_source']}, best step {run['best_step']}, "
                  f"{run['seconds']:.0f} s; "
                  + ", ".join(f"{k} {v:.3f}" for k, v in run["constants"].items()))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {args.json}")


def _loso_baselines(args: argparse.Namespace) -> list[Any]:
    """cv, cv3 and, where its weights are, the paper's synthetic-trained model."""
    from sfmgnet.evaluate.registry import network_predictors
    from sfmgnet.evaluate.sfmg_baseline import baseline_predictors

    known = baseline_predictors()
    predictors = [known["cv"], known["cv3"]]
    if args.synthetic_model.is_file():
        try:
            synthetic = network_predictors(args.synthetic_model, prefix="sfmgnet-synthetic")
        except ValueError as error:
            raise CommandError(f"--synthetic-model: {error}") from error
        predictors.append(synthetic["sfmgnet-synthetic"])
    return predictors
