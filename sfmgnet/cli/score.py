"""``sfmgnet score``: predict recordings that have no future to score against (a fleet's
logs, a new dataset), in this process or on a Ray cluster, written as Parquet or Trajnet++."""

from __future__ import annotations

import argparse
import importlib.util
import logging
import time
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    DATA_ROOT_HELP,
    CommandError,
    add_ray_arguments,
    data_root_of,
    name_list,
)
from sfmgnet.contract import GOAL_SOURCES
from sfmgnet.model_card import SHIPPED_MODEL

logger = logging.getLogger("sfmgnet")


def observed_scenes(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, dict[str, int]]]:
    """The observation windows (every frame as now) of every ``--scenes`` scene and
    ``--tracks`` file, and each scene's frames per 0.4 s step by recording."""
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.data.base import Recording, Scene
    from sfmgnet.data.opentraj_files import read_tracks
    from sfmgnet.evaluate.windows import observation_windows

    scenes: dict[str, Any] = {}
    for name in args.scenes:
        try:
            scenes[name] = load_scene(data_root_of(args), name)
        except SceneUnavailableError as error:
            raise CommandError(f"--scenes: {error}") from error
    for path in args.tracks:
        if not path.is_file():
            raise CommandError(f"--tracks: no such file: {path}")
        tracks, notes = read_tracks(path, "frame_id_x_y")
        for note in notes:
            logger.warning("%s", note)
        if not len(tracks):
            raise CommandError(f"--tracks: {path} has no usable row of 'frame id x y'")
        if path.stem in scenes:
            raise CommandError(f"--tracks: a second scene named {path.stem!r}")
        scenes[path.stem] = Scene(path.stem, (Recording(path.stem, tracks, notes=notes),))
    if not scenes:
        raise CommandError("nothing to score: give --scenes and/or --tracks")
    strides = {name: {r.name: r.tracks.frame_stride for r in scene.recordings}
               for name, scene in scenes.items()}
    return {name: observation_windows(scene) for name, scene in scenes.items()}, strides


def cmd_score(args: argparse.Namespace) -> None:
    """Predict every observation window of the recordings with one predictor; write them."""
    from sfmgnet.data.trajnet import write_predictions
    from sfmgnet.evaluate.prediction_files import (
        FORMATS,
        prediction_columns,
        trajnet_predictions,
        write_parquet,
    )
    from sfmgnet.evaluate.ray_predictions import RAY_INSTALL_HINT
    from sfmgnet.evaluate.registry import PredictorError, build_predictors

    out_format = FORMATS.get(args.out.suffix)
    if out_format is None:
        raise CommandError(f"--out: {args.out.suffix or 'no suffix'}: name a "
                           f"{' or '.join(FORMATS)} file")
    if out_format == "parquet" and importlib.util.find_spec("pyarrow") is None:
        raise CommandError(f"--out: Parquet needs pyarrow: {RAY_INSTALL_HINT}")
    scenes, strides = observed_scenes(args)
    try:
        (predictor,), _ = build_predictors([args.predictor], goal_source=args.goal_source,
                                           model=args.model, onnx_model=args.onnx_model)
    except PredictorError as error:
        flag = {"names": "--predictor", "onnx_model": "--onnx-model"}.get(error.parameter,
                                                                         "--model")
        raise CommandError(f"{flag}: {error}") from error
    started = time.perf_counter()
    if args.ray is not None:
        predicted = predict_on_ray(scenes, args)
    else:
        predicted = {name: predictor.predict(windows) for name, windows in scenes.items()}
    seconds = time.perf_counter() - started
    args.out.parent.mkdir(parents=True, exist_ok=True)
    targets = sum(int(w.target_mask.sum()) for w in scenes.values())
    if out_format == "parquet":
        import numpy as np

        parts = [prediction_columns(w, predicted[n], strides[n]) for n, w in scenes.items()]
        write_parquet(args.out, {k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
    else:
        found = []
        for name, windows in scenes.items():
            found += trajnet_predictions(windows, predicted[name], strides[name], len(found))
        write_predictions(args.out, found)
    print(f"{targets} targets at {sum(w.n_scenes for w in scenes.values())} frames of "
          f"{', '.join(scenes)} predicted by {args.predictor} in {seconds:.1f} s "
          f"({targets / max(seconds, 1e-9):.0f} targets/s"
          f"{', on Ray ' + args.ray if args.ray else ''}) -> {args.out}")


def predict_on_ray(scenes: dict[str, Any], args: argparse.Namespace) -> dict[str, Any]:
    """``args.predictor``'s prediction of every scene, made on the Ray cluster ``args.ray``."""
    from sfmgnet.evaluate.ray_predictions import PredictorSpec, RayScoring, RayUnavailableError

    spec = PredictorSpec((args.predictor,), args.goal_source, args.model,
                         onnx_model=args.onnx_model)
    try:
        predicted = RayScoring(args.ray, args.ray_workers, args.ray_block_entries).predict(
            scenes, spec)
    except RayUnavailableError as error:
        raise CommandError(str(error)) from error
    return {name: predicted[name][args.predictor] for name in scenes}


def register(commands: Any) -> None:
    """Add ``score`` to ``commands`` (argparse subparsers)."""
    score = commands.add_parser(
        "score", help="predict recordings without a future (Parquet or Trajnet++ out)",
        description="At every annotated frame of each recording as now (its first 2.8 s "
                    "included), everyone annotated then and one 0.4 s step before is "
                    "predicted 12 steps ahead from up to 8 observed steps by one predictor; "
                    "written as Parquet (one row per target and step, with the "
                    "spread where the predictor states one) or Trajnet++'s submission format "
                    "(.ndjson), in the order a single process gives them, with or without "
                    "--ray.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    score.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    score.add_argument("--scenes", type=name_list, default=[],
                       help="comma-separated OpenTraj scenes (their futures are not read)")
    score.add_argument("--tracks", type=Path, nargs="*", default=[],
                       help="files of 'frame id x y' rows [m], annotated every 0.4 s (the "
                            "frame stride is inferred); each file a scene named by its stem")
    score.add_argument("--predictor", default="sfmgnet-onnx",
                       help="a predictor name of `sfmgnet evaluate`")
    score.add_argument("--goal-source", choices=GOAL_SOURCES, default=None,
                       help="goal direction of the sfmgnet* predictors (default: the card's)")
    score.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    score.add_argument("--onnx-model", type=Path, default=SHIPPED_MODEL)
    score.add_argument("--out", type=Path, required=True,
                       help="the file to write: .parquet or .ndjson (Trajnet++)")
    add_ray_arguments(score)
    score.set_defaults(handler=cmd_score)
