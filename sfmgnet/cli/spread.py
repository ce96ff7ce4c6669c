"""``sfmgnet calibrate-spread``: fit a model's position covariances on its training scenes;
``sfmgnet plot-calibration``: the reliability figure of ``sfmgnet evaluate``'s results."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    CommandError,
    add_calibration_arguments,
    data_root_of,
    write_into_cards,
)

logger = logging.getLogger("sfmgnet")

#: Futures per target the mode variance scale is fitted with.
CALIBRATION_MODES = 5
#: Targets per scene the mode variance scale (one number) is fitted on at most: every k-th
#: start frame (univ's 28,000 windows, five rollouts each, would take half an hour).
MODE_FIT_WINDOWS = 1500


def cmd_calibrate_spread(args: argparse.Namespace) -> None:
    """Fit the spread of ``--model`` on its training scenes; writes <model>.spread.json."""
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.graph_predictor import network_inputs
    from sfmgnet.evaluate.modes import NetworkModes, load_mode_calibration, modes_path_for
    from sfmgnet.evaluate.registry import PredictorError, build_predictors
    from sfmgnet.evaluate.windows import scene_windows
    from sfmgnet.nn.weights import training_scenes
    from sfmgnet.train.mode_calibration import subsampled
    from sfmgnet.train.spread_calibration import (
        calibrate_spread,
        choose_mode_scale,
        save_spread_calibration,
        spread_path_for,
        spread_samples,
    )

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
    samples, inputs = {}, {}
    for name, windows in scenes.items():
        inputs[name] = network_inputs(windows, predictor.goal_config, predictor.goal_source,
                                      predictor.ablation, predictor.window_steps)
        samples[name] = spread_samples(inputs[name]["window"], predictor.run_inputs(
            inputs[name]), windows)
        logger.info("%s: %d windows", name, len(samples[name].features))
    calibration = calibrate_spread(samples, next(iter(scenes.values())).step_s)
    report: dict[str, Any] = {"windows": {n: len(s.features) for n, s in samples.items()}}
    modes_file = modes_path_for(args.model)
    if modes_file.is_file():
        modes = NetworkModes(predictor, load_mode_calibration(modes_file))
        per_scene = []
        for windows in scenes.values():
            some = subsampled(windows, MODE_FIT_WINDOWS)
            window = network_inputs(some, predictor.goal_config, predictor.goal_source,
                                    predictor.ablation, predictor.window_steps)["window"]
            per_scene.append((window, modes.predict_modes(some, CALIBRATION_MODES), some))
        calibration, scores = choose_mode_scale(calibration, per_scene)
        report["mode_scale_mixture_nll"] = {f"{k:g}": v for k, v in scores.items()}
    else:
        logger.warning("%s: no mode calibration, the mode variance scale stays 1 (run "
                       "`sfmgnet calibrate-modes` first)", args.model)
    out = spread_path_for(args.model)
    save_spread_calibration(out, calibration, report)
    write_into_cards(args.cards, spread=calibration)
    print(f"cv-spread σ_t = {calibration.cv_spread_mps:.3f} m/s × t, mode variance scale "
          f"{calibration.mode_variance_scale:g} (fitted on {', '.join(names)})")
    print(f"wrote {out}")


def cmd_plot_calibration(args: argparse.Namespace) -> None:
    """Predicted against observed coverage of every predictor with a spread."""
    from sfmgnet.plots_calibration import plot_reliability

    curves = {}
    for path in args.results:
        try:
            results = json.loads(Path(path).read_text())
            rows = results["scenes"]
        except (OSError, json.JSONDecodeError, KeyError, TypeError) as error:
            raise CommandError(f"results: {path}: not the JSON of `sfmgnet evaluate` "
                               f"({error})") from error
        for scene, row in rows.items():
            for name, entry in row.items():
                if isinstance(entry, dict) and "spread" in entry:
                    curves[f"{name} on {scene}"] = entry["spread"]
    if not curves:
        raise CommandError("results: no predictor with a spread in them (evaluate a model "
                           "with a spread calibration, or cv-spread)")
    print(f"wrote {plot_reliability(curves, args.out)}")


def register(commands: Any) -> None:
    calibrate = commands.add_parser(
        "calibrate-spread", help="fit a model's position covariances on its training scenes",
        description="Roll out every target window of the training scenes and fit the "
                    "along- and across-path variances of each horizon step (sfmgnet."
                    "uncertainty) by the Gaussian likelihood of the truth, each scene alike; "
                    "the modes' variance scale by the mixture's likelihood (with the model's "
                    "mode calibration); and the cv-spread baseline's σ_t = c t. Writes "
                    "<model>.spread.json, which `sfmgnet export` puts in the card.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_calibration_arguments(calibrate, "the spread")
    calibrate.set_defaults(handler=cmd_calibrate_spread)

    plot = commands.add_parser(
        "plot-calibration", help="reliability figure of stated spreads",
        description="From the JSON of `sfmgnet evaluate --json` (one or several, e.g. one per "
                    "left-out scene): the share of truths inside each nominal ellipse "
                    "(10 ... 90 %) against its probability, at horizon steps 4, 8 and 12.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    plot.add_argument("results", type=Path, nargs="+", help="`sfmgnet evaluate` JSON files")
    plot.add_argument("--out", type=Path, default=Path("runs/calibration.png"),
                      help="PNG to write")
    plot.set_defaults(handler=cmd_plot_calibration)
