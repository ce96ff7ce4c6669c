"""``sfmgnet evaluate`` and ``goals-eval``: predictors and goal estimates on real and
synthetic windows."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from sfmgnet.cli.alone import evaluate_alone, format_alone
from sfmgnet.cli.common import (
    DATA_ROOT_HELP,
    CommandError,
    add_ray_arguments,
    data_root_of,
    name_list,
    positive_float,
    positive_int,
)
from sfmgnet.cli.conditional import (
    evaluate_conditional,
    format_conditional,
    format_intervals,
    format_speed_table,
    ratio_intervals,
)
from sfmgnet.cli.modes import print_modes
from sfmgnet.contract import (
    DEFAULT_GOAL_SOURCE,
    DEFAULT_MODE_SPREAD_MPS,
    GOAL_SOURCES,
    MAX_MODES,
    NOISE_HISTORY_S,
)
from sfmgnet.model_card import SHIPPED_MODEL

logger = logging.getLogger("sfmgnet")


def mode_count(text: str) -> int:
    value = int(text)
    if not 1 <= value <= MAX_MODES:
        raise argparse.ArgumentTypeError(f"must be 1 to {MAX_MODES}, got {value}")
    return value
#: The flag of each parameter a predictor error names.
PREDICTOR_FLAGS = {"names": "--predictors", "model": "--model",
                   "synthetic_model": "--synthetic-model", "onnx_model": "--onnx-model"}


def _synthetic_windows(args: argparse.Namespace) -> tuple[object, object]:
    """Protocol windows of ``args.split`` of the crowd ``args.synthetic``, exact and with 5 cm
    of position noise on the observed steps (the simulator's positions are exact; trackers
    see noise)."""
    from sfmgnet.evaluate.goals import synthetic_windows
    from sfmgnet.evaluate.windows import with_position_noise
    from sfmgnet.sim.crowd import SyntheticCrowd

    try:
        crowd = SyntheticCrowd.load(args.synthetic)
    except (OSError, ValueError) as error:
        raise CommandError(f"--synthetic: {error}") from error
    windows = synthetic_windows(crowd.arrays(), crowd.runs_in(args.split), crowd.dt_s, 0.4)
    return windows, with_position_noise(windows, 0.05, seed=0)


def cmd_evaluate(args: argparse.Namespace) -> None:
    """Run predictors over real scenes under the 8/12 protocol and print the table."""
    import json

    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.harness import (
        evaluate,
        format_collision_table,
        format_table,
        format_trajnet_collision_table,
    )
    from sfmgnet.evaluate.registry import PredictorError, build_predictors
    from sfmgnet.evaluate.spread import format_spread_table
    from sfmgnet.evaluate.windows import scene_windows

    root = data_root_of(args)
    teacher_forced = args.protocol == "teacher-forced"
    try:
        predictors, seen = build_predictors(args.predictors, args.protocol, args.goal_source,
                                            args.model, args.synthetic_model, args.onnx_model)
    except PredictorError as error:
        raise CommandError(f"{PREDICTOR_FLAGS[error.parameter]}: {error}") from error
    scenes, unavailable = {}, []
    if args.format == "trajnet":
        scenes = trajnet_scenes(root)
    for name in [n for n in args.scenes if n != "none" and args.format == "opentraj"]:
        try:
            scenes[name] = scene_windows(load_scene(root, name))
        except SceneUnavailableError as error:
            logger.warning("%s", error)
            unavailable.append(name)
    if args.synthetic is not None:
        clean, noisy = _synthetic_windows(args)
        scenes[f"synthetic-{args.split}"] = clean
        scenes[f"synthetic-{args.split}+noise5cm"] = noisy
    if not scenes:
        wanted = [n for n in args.scenes if n != "none"]
        raise CommandError(f"--scenes: none of {', '.join(wanted)} is available under {root}"
                           if wanted else "nothing to evaluate: give --scenes and/or "
                           "--synthetic")
    if args.ray is not None:
        predictors = ray_gathered(scenes, args)
    errors: dict[str, Any] = {}
    results = evaluate(scenes, predictors, errors)
    results["unavailable"] = unavailable
    results["protocol"]["name"] = args.protocol
    results["seen_in_training"] = {name: [s for s in scenes if s in seen.get(name, [])]
                                   for name in args.predictors}
    if teacher_forced:
        print("TEACHER-FORCED (the paper's protocol: every step is given the true velocity and "
              "the true neighbours; not a forecast)")
    print("ADE/FDE [m], 8 observed / 12 predicted steps of 0.4 s")
    print(format_table(results))
    print()
    print("near-collision rate [% of future steps with two pedestrians closer than 0.1 m]")
    print(format_collision_table(results))
    print()
    print("Trajnet++ Col-I / Col-II [% of targets whose prediction comes within 0.2 m of "
          "another's prediction / true future, segments sampled at ends and middle]")
    print(format_trajnet_collision_table(results))
    print("ground truth: " + ", ".join(
        f"{scene} near-collisions {100 * t['collision_rate']:.2f}%, Col-I {t['col1']:.2f}%"
        for scene, t in results["ground_truth"].items()))
    print()
    print("ADE [m] by the target's observed mean speed (windows): standing < 0.1 m/s, slow "
          "0.1-0.6, walking 0.6-1.0, fast >= 1.0")
    print(format_speed_table(results))
    if spread_table := format_spread_table(results):
        print()
        print(spread_table)
    results["intervals"] = ratio_intervals(scenes, errors, args.predictors)
    if any(results["intervals"].values()):
        print()
        print("ADE and FDE ratios with 95% block-bootstrap intervals (blocks of 20 consecutive "
              "start frames; '(noise)': the interval holds 1)")
        print(format_intervals(results["intervals"]))
    if args.condition == "nearest":
        if teacher_forced:
            raise CommandError("--condition: not under the teacher-forced protocol")
        results["conditional"] = evaluate_conditional(scenes, predictors, errors,
                                                      args.condition_stride)
        print()
        print("CONDITIONAL: each target that comes within 1 m of another annotated person in "
              "the true future, scored without and with that person's true future as a plan"
              + (f" (the targets of every {args.condition_stride}th start frame)"
                 if args.condition_stride > 1 else ""))
        print(format_conditional(results["conditional"]))
    if args.alone:
        results["alone"] = evaluate_alone(scenes, predictors, errors)
        print()
        print("ALONE: each target predicted as the only person in its snapshot, the velocity "
              "filter's noise statistic pooled over the session's causal history (the "
              f"recording's last {NOISE_HISTORY_S:.0f} s of snapshots); ADE/FDE [m] on the "
              "same targets")
        print(format_alone(results["alone"]))
    if any(results["seen_in_training"].values()):
        print("* seen in training: " + "; ".join(
            f"{name} on {', '.join(found)}" for name, found in results["seen_in_training"].items()
            if found) + " (not a forecast of an unseen scene)")
    if unavailable:
        print(f"unavailable under {root}: {', '.join(unavailable)}")
    if args.modes > 1:
        if teacher_forced:
            raise CommandError("--modes: not under the teacher-forced protocol")
        results["modes"] = print_modes(scenes, predictors, args)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {args.json}")


def ray_gathered(scenes: dict[str, Any], args: argparse.Namespace) -> list[Any]:
    """``args.predictors`` predicted on the Ray cluster ``args.ray``, as predictors of the
    harness (its metrics run here, on the very same code)."""
    from sfmgnet.evaluate.ray_predictions import (
        PredictorSpec,
        RayScoring,
        RayUnavailableError,
        gathered_predictors,
    )

    for flag, used in (("--modes", args.modes > 1), ("--condition", args.condition != "none"),
                       ("--alone", args.alone),
                       ("--protocol teacher-forced", args.protocol != "rollout")):
        if used:
            raise CommandError(f"--ray: not with {flag} (only the single futures of the "
                               "rollout protocol are predicted on Ray)")
    spec = PredictorSpec(tuple(args.predictors), args.goal_source, args.model,
                         args.synthetic_model, args.onnx_model)
    scoring = RayScoring(args.ray, args.ray_workers, args.ray_block_entries)
    try:
        return gathered_predictors(scenes, spec, scoring)
    except RayUnavailableError as error:
        raise CommandError(str(error)) from error


def trajnet_scenes(root: Path) -> dict[str, Any]:
    """Every Trajnet++ file under ``root`` as a scene of windows."""
    from sfmgnet.data.trajnet import TrajnetFormatError
    from sfmgnet.evaluate.trajnet import trajnet_folder_windows

    try:
        scenes = trajnet_folder_windows(root)
    except (OSError, TrajnetFormatError) as error:
        raise CommandError(f"--data-root: {error}") from error
    if not scenes:
        raise CommandError(f"--data-root: no .ndjson file under {root}")
    return scenes


def cmd_predict_trajnet(args: argparse.Namespace) -> None:
    """Predict every Trajnet++ file under --data-root with one predictor, written in
    Trajnet++'s submission format under --out (the same relative paths)."""
    from sfmgnet.data.trajnet import TrajnetFormatError, read_trajnet, write_predictions
    from sfmgnet.evaluate.registry import PredictorError, build_predictors
    from sfmgnet.evaluate.trajnet import predictions_as_trajnet, trajnet_windows

    root = Path(args.data_root)
    try:
        (predictor,), _ = build_predictors([args.predictor], model=args.model,
                                           onnx_model=args.onnx_model)
    except PredictorError as error:
        raise CommandError(f"{PREDICTOR_FLAGS[error.parameter]}: {error}") from error
    files = sorted(root.rglob("*.ndjson"))
    if not files:
        raise CommandError(f"--data-root: no .ndjson file under {root}")
    for path in files:
        try:
            scenes = read_trajnet(path)
        except (OSError, TrajnetFormatError) as error:
            raise CommandError(f"--data-root: {error}") from error
        windows, usable = trajnet_windows(scenes, path.stem)
        out = args.out / path.relative_to(root)
        out.parent.mkdir(parents=True, exist_ok=True)
        positions = predictor.predict(windows).positions if usable else None
        write_predictions(out, [] if positions is None else
                          predictions_as_trajnet(windows, usable, scenes, positions))
        print(f"{path}: {len(usable)} of {len(scenes)} scenes predicted by {args.predictor} "
              f"-> {out}")


def cmd_goals_eval(args: argparse.Namespace) -> None:
    """Angular error of the goal direction e_α: the IMM against the last heading."""
    import json

    from sfmgnet.config import GoalConfig
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.goals import scene_goal_errors
    from sfmgnet.evaluate.windows import scene_windows

    config = GoalConfig()
    results: dict[str, object] = {"scenes": {}, "config": config.to_dict(), "unavailable": []}
    scenes = results["scenes"]
    if args.scenes:
        root = data_root_of(args)
        for name in args.scenes:
            try:
                windows = scene_windows(load_scene(root, name))
            except SceneUnavailableError as error:
                logger.warning("%s", error)
                results["unavailable"].append(name)
                continue
            scenes[name] = scene_goal_errors(windows, config)
    if args.synthetic is not None:
        clean, noisy = _synthetic_windows(args)
        scenes["synthetic"] = scene_goal_errors(clean, config)
        scenes["synthetic+noise5cm"] = scene_goal_errors(noisy, config)
    if not scenes:
        raise CommandError("nothing to evaluate: give --scenes and/or --synthetic")
    print("angular error of e_alpha vs the direction to the position 4.8 s later [deg], "
          "mean / median (windows)")
    names = ["imm", "heading", "imm+destinations", "imm-without-social-forces"]
    print("| scene | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for scene, row in scenes.items():
        cells = [f"{row[n]['mean_deg']:.1f} / {row[n]['median_deg']:.1f} ({row[n]['windows']})"
                 if n in row else "-" for n in names]
        print(f"| {scene} | " + " | ".join(cells) + " |")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {args.json}")


def register(commands: Any) -> None:
    """Add this module's subcommands to ``commands`` (argparse subparsers)."""
    evaluate = commands.add_parser(
        "evaluate", help="evaluate predictors on real scenes (ETH/UCY)",
        description="Every window of 8 observed and 12 predicted 0.4 s steps at which the "
                    "target is annotated throughout; ADE/FDE over targets, near-collision "
                    "rates over every pedestrian of each window.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    evaluate.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    evaluate.add_argument("--scenes", type=name_list, default=["eth", "zara01", "univ"],
                          help="comma-separated scene names (eth, hotel, zara01, zara02, univ; "
                               "'none' for only --synthetic)")
    evaluate.add_argument("--predictors", type=name_list, default=["cv", "cv3", "sfmg"],
                          help="comma-separated predictor names")
    evaluate.add_argument("--synthetic", type=Path, default=None,
                          help="also evaluate on a split of this synthetic crowd (clean, and "
                               "with 5 cm position noise)")
    evaluate.add_argument("--split", choices=("train", "dev", "test"), default="dev",
                          help="split of --synthetic")
    evaluate.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"),
                          help="SFMGNet weights for the sfmgnet* predictors")
    evaluate.add_argument("--synthetic-model", type=Path,
                          default=Path("models/sfmgnet-synthetic.pt"),
                          help="the paper's synthetic-trained weights (sfmgnet-synthetic*)")
    evaluate.add_argument("--onnx-model", type=Path, default=SHIPPED_MODEL,
                          help="exported graph for the sfmgnet-onnx predictor")
    evaluate.add_argument("--protocol", choices=("rollout", "teacher-forced"),
                          default="rollout",
                          help="rollout: predict from the observation alone; teacher-forced: "
                               "the paper's protocol, which hands every predicted step the "
                               "true velocity and neighbours (cv and sfmgnet* only)")
    evaluate.add_argument("--goal-source", choices=GOAL_SOURCES, default=None,
                          help="goal direction of the sfmgnet* predictors: the IMM's e_α, the "
                               "last heading, or the mean heading of the last 3 steps "
                               f"(default: each model's card, else {DEFAULT_GOAL_SOURCE})")
    evaluate.add_argument("--modes", type=mode_count, default=1,
                          help="also score M futures per target (1-9): minADE_M/minFDE_M, the "
                               "NLL and calibration of the network predictors' modes beside "
                               "the sampled constant-velocity baseline (1: single futures only)")
    evaluate.add_argument("--mode-spread", type=positive_float, default=DEFAULT_MODE_SPREAD_MPS,
                          help="σ_t = this × t [m/s] of each mode's Gaussian in the NLL")
    evaluate.add_argument("--condition", choices=("none", "nearest"), default="none",
                          help="nearest: also the conditional protocol: every target that "
                               "comes within 1 m of another annotated person in the true "
                               "future, scored without and with that person's true future "
                               "as a plan (predictors that read plans)")
    evaluate.add_argument("--condition-stride", type=positive_int, default=1,
                          help="--condition nearest: only the targets of every K-th start "
                               "frame (consecutive ones share most of their steps), for a "
                               "dense scene's cost; printed with the table and in the JSON")
    evaluate.add_argument("--alone", action="store_true",
                          help="also the one-person protocol: every target predicted alone in "
                               "its snapshot, with and without the noise statistic of the "
                               f"recording's last {NOISE_HISTORY_S:.0f} s pooled as a session "
                               "would (network predictors)")
    evaluate.add_argument("--format", choices=("opentraj", "trajnet"), default="opentraj",
                          help="opentraj: --scenes of an OpenTraj-layout root; trajnet: every "
                               "Trajnet++ .ndjson file under --data-root, each a scene (its "
                               "primary pedestrian the target; --scenes ignored)")
    evaluate.add_argument("--json", type=Path, default=None, help="write the results here")
    add_ray_arguments(evaluate)
    evaluate.set_defaults(handler=cmd_evaluate)

    trajnet = commands.add_parser(
        "predict-trajnet", help="predict Trajnet++ files, written in its submission format",
        description="Every .ndjson file under --data-root, predicted by --predictor (its "
                    "scenes' primary pedestrians and their neighbours, 12 steps of 0.4 s), "
                    "written under --out with the same relative paths, for Trajnet++'s own "
                    "evaluator.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    trajnet.add_argument("--data-root", type=Path, required=True,
                         help="folder of Trajnet++ .ndjson files (with or without futures)")
    trajnet.add_argument("--out", type=Path, required=True, help="folder to write into")
    trajnet.add_argument("--predictor", default="sfmgnet",
                         help="a predictor name of `sfmgnet evaluate`")
    trajnet.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    trajnet.add_argument("--onnx-model", type=Path, default=SHIPPED_MODEL)
    trajnet.set_defaults(handler=cmd_predict_trajnet)

    goals = commands.add_parser(
        "goals-eval", help="how well the IMM estimates the goal direction",
        description="Angular error between e_alpha at the last observed step and the direction "
                    "to the true position 12 steps (4.8 s) later, for the IMM (with and "
                    "without the scene's destinations) and the last observed heading.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    goals.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    goals.add_argument("--scenes", type=name_list, default=["eth", "zara01", "univ"],
                       help="comma-separated real scenes")
    goals.add_argument("--synthetic", type=Path, default=None,
                       help="also a synthetic crowd file (from `sfmgnet simulate`)")
    goals.add_argument("--split", choices=("train", "dev", "test"), default="test",
                       help="split of the synthetic crowd")
    goals.add_argument("--json", type=Path, default=None, help="write the results here")
    goals.set_defaults(handler=cmd_goals_eval)
