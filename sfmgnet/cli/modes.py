"""``sfmgnet calibrate-modes``: fit a model's mode probabilities on its training scenes; and
the multimodal part of ``sfmgnet evaluate --modes``."""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING, Any

from sfmgnet.cli.common import (
    CommandError,
    add_calibration_arguments,
    data_root_of,
    write_into_cards,
)

if TYPE_CHECKING:
    pass

logger = logging.getLogger("sfmgnet")


def multimodal_predictors(predictors: list[Any], args: argparse.Namespace) -> list[Any]:
    """The network predictors of an evaluation as multimodal ones (each with its model's
    calibration), then the sampled constant-velocity baseline."""
    from sfmgnet.evaluate.modes import (
        NetworkModes,
        SampledConstantVelocity,
        load_mode_calibration,
        modes_path_for,
    )

    chosen: list[Any] = []
    for predictor in predictors:
        if not hasattr(predictor, "run_inputs"):
            continue
        if predictor.name == "sfmgnet-onnx":
            source = f"{args.onnx_model}'s card"
            calibration = predictor.engine.mode_calibration
        else:
            model = (args.synthetic_model if predictor.name.startswith("sfmgnet-synthetic")
                     else args.model)
            source = str(modes_path_for(model))
            try:
                calibration = load_mode_calibration(modes_path_for(model))
            except FileNotFoundError:
                calibration = None
            except ValueError as error:
                raise CommandError(f"--model: {error}") from error
        if calibration is None:
            raise CommandError(f"--modes: {predictor.name} has no mode calibration ({source}); "
                               f"run `sfmgnet calibrate-modes --model {args.model}`")
        chosen.append(NetworkModes(predictor, calibration))
    return [*chosen, SampledConstantVelocity()]


def print_modes(scenes: dict[str, Any], predictors: list[Any], args: argparse.Namespace
                ) -> dict[str, Any]:
    from sfmgnet.evaluate.modes import (
        evaluate_modes,
        format_calibration_table,
        format_modes_table,
    )

    multimodal = multimodal_predictors(predictors, args)
    results = evaluate_modes(scenes, multimodal, args.modes, args.mode_spread)
    print()
    print(format_modes_table(results))
    for predictor in multimodal[:-1]:
        print()
        print(format_calibration_table(results, predictor.name))
    return results


def cmd_calibrate_modes(args: argparse.Namespace) -> None:
    """Fit the mode probabilities of ``--model`` on its training scenes."""
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.modes import NetworkModes, modes_path_for
    from sfmgnet.evaluate.registry import PredictorError, build_predictors
    from sfmgnet.evaluate.windows import scene_windows
    from sfmgnet.goals.modes import ModeCalibration
    from sfmgnet.nn.weights import training_scenes
    from sfmgnet.train.mode_calibration import calibrate_modes, save_mode_calibration

    try:
        (predictor,), _ = build_predictors(["sfmgnet"], model=args.model)
    except PredictorError as error:
        raise CommandError(f"--model: {error}") from error
    names = args.scenes or training_scenes(args.model)
    if not names:
        raise CommandError(f"--scenes: {args.model} names no real training scenes; give them")
    root = data_root_of(args)
    try:
        scenes = {name: scene_windows(load_scene(root, name)) for name in names}
    except SceneUnavailableError as error:
        raise CommandError(f"--scenes: {error}") from error
    n_hyp = predictor.goal_config.n_hypotheses
    calibration, report = calibrate_modes(
        NetworkModes(predictor, ModeCalibration.uncalibrated(n_hyp)), scenes)
    out = modes_path_for(args.model)
    save_mode_calibration(out, calibration, names, report)
    write_into_cards(args.cards, mode_calibration=calibration)
    print(f"rank logits {[round(v, 3) for v in calibration.rank_logits]}, "
          f"log μ weight {calibration.log_mu_weight:.3f}, uniform weight "
          f"{calibration.uniform_weight:.2f} (fitted on {', '.join(names)})")
    print(f"wrote {out}")


def register(commands: Any) -> None:
    calibrate = commands.add_parser(
        "calibrate-modes", help="fit a model's mode probabilities on its training scenes",
        description="Roll out every candidate goal (the single-future goal and each IMM "
                    "hypothesis) of every target window and fit the softmax that gives each "
                    "candidate its probability of being the closest to the truth; writes "
                    "<model>.modes.json, which `sfmgnet export` puts in the card.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_calibration_arguments(calibrate, "the calibration")
    calibrate.set_defaults(handler=cmd_calibrate_modes)
