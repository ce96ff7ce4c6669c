"""``sfmgnet plot-case``, ``plot-forces`` and ``plot-scene``: the figures of the docs."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    DATA_ROOT_HELP,
    CommandError,
    data_root_of,
    frame_range,
    name_list,
    with_flags,
)

logger = logging.getLogger("sfmgnet")


def scene_and_predictor(args: argparse.Namespace) -> tuple[Any, Any]:
    """The windows of ``--scene`` and the ``sfmgnet`` predictor of ``--model``."""
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.registry import network_predictors
    from sfmgnet.evaluate.windows import scene_windows

    root = data_root_of(args)
    try:
        return (scene_windows(load_scene(root, args.scene)),
                network_predictors(args.model)["sfmgnet"])
    except (SceneUnavailableError, FileNotFoundError, ValueError) as error:
        raise CommandError(str(error)) from error


def cmd_plot_case(args: argparse.Namespace) -> None:
    """The paper's case study: real, predicted and SFMG-simulated trajectories, and one
    pedestrian's forces over time."""
    import numpy as np

    from sfmgnet.evaluate.sfmg_baseline import SFMGBaseline
    from sfmgnet.evaluate.windows import OBSERVED_STEPS
    from sfmgnet.plots import plot_case

    windows, predictor = scene_and_predictor(args)
    first, last = args.frames
    stride = np.diff(np.unique(windows.start_frame)).min() if windows.n_scenes > 1 else 1
    now = windows.start_frame + (OBSERVED_STEPS - 1) * stride
    inside = np.flatnonzero((windows.start_frame >= first) & (now <= last))
    if not len(inside):
        raise CommandError(f"--frames: no window of {args.scene} observed within "
                           f"{first}..{last}")
    # The scene holding the most of the listed pedestrians (the earliest on a tie).
    present = np.isin(windows.agent_id[inside], args.ids) & windows.agent_mask[inside]
    chosen = inside[int(np.argmax(present.sum(axis=1)))]
    batch = windows.select(np.array([chosen]))
    try:
        figures = plot_case(batch, 0, args.ids, args.focus, predictor.predict(batch),
                            SFMGBaseline().predict(batch), args.out, args.out_forces)
    except ValueError as error:
        raise CommandError(with_flags(str(error), {"focus_id": "--focus"})) from error
    print(f"scene observed from frame {batch.start_frame[0]}; wrote {figures[0]} and "
          f"{figures[1]}")


def cmd_plot_plan(args: argparse.Namespace) -> None:
    """A recorded scene with one pedestrian replaced by a robot that takes another path."""
    import numpy as np

    from sfmgnet.evaluate.plans import busiest_target, plan_effect, turned_plan
    from sfmgnet.plots_plan import plot_plan_effect

    windows, predictor = scene_and_predictor(args)
    scene, row = busiest_target(windows)
    plan = turned_plan(windows, scene, row, args.turn_deg)
    effect = plan_effect(predictor, windows, scene, row, plan)
    moved = int((effect.shift_m > 0.01).sum())
    robot_id = int(windows.agent_id[scene, row])
    title = (f"{args.scene}, observed from frame {windows.start_frame[scene]}: pedestrian "
             f"{robot_id} replaced by a robot on its real path turned {args.turn_deg:g}°; "
             f"{moved} others' predictions move by more than 1 cm (most: "
             f"{effect.shift_m.max():.2f} m)")
    out = plot_plan_effect(windows, scene, effect, title, args.out)
    print(title)
    for k in np.argsort(-effect.shift_m)[:5]:
        if effect.shift_m[k] > 0:
            print(f"  pedestrian {int(windows.agent_id[scene, k])}: predicted path moves by up "
                  f"to {effect.shift_m[k]:.3f} m")
    print(f"wrote {out}")


def cmd_plot_forces(args: argparse.Namespace) -> None:
    """What real data changed in each force: real-trained beside synthetic-trained."""
    from sfmgnet.nn.calibrated import CalibratedSFMGNet
    from sfmgnet.nn.weights import load_network
    from sfmgnet.plots import plot_force_profiles

    try:
        real = load_network(args.model)
        synthetic = load_network(args.synthetic_model)
    except (FileNotFoundError, ValueError) as error:
        raise CommandError(str(error)) from error
    constants = real.constants() if isinstance(real, CalibratedSFMGNet) else {}
    out = plot_force_profiles({"real-data (sfmgnet)": real,
                               "synthetic (sfmgnet-synthetic)": synthetic}, constants, args.out)
    print(f"wrote {out}")


def cmd_plot_interactions(args: argparse.Namespace) -> None:
    """Each force of the real-data model against the distance and time to the closest
    approach, on real scenes."""
    from sfmgnet.contract import DEFAULT_GOAL_SOURCE
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.windows import scene_windows
    from sfmgnet.nn.calibrated import CalibratedSFMGNet
    from sfmgnet.nn.weights import load_network, training_card
    from sfmgnet.plots_interactions import plot_interactions

    try:
        net = load_network(args.model)
    except (FileNotFoundError, ValueError) as error:
        raise CommandError(f"--model: {error}") from error
    if not isinstance(net, CalibratedSFMGNet):
        raise CommandError(f"--model: {args.model} is the paper's synthetic-trained model; "
                           "its pedestrian force does not read closest approaches")
    root = data_root_of(args)
    try:
        scenes = {name: scene_windows(load_scene(root, name)) for name in args.scenes}
    except SceneUnavailableError as error:
        raise CommandError(f"--scenes: {error}") from error
    source = training_card(args.model).get("goal_source", DEFAULT_GOAL_SOURCE)
    print(f"wrote {plot_interactions(net, scenes, source, args.out)}")


def _id_range(text: str) -> list[int]:
    ids: list[int] = []
    try:
        for part in text.split(","):
            low, _, high = part.partition("-")
            ids.extend(range(int(low), int(high or low) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ids like 84-91 or 84,85, got {text!r}"
                                         ) from None
    return ids


def cmd_plot_scene(args: argparse.Namespace) -> None:
    """Draw a stretch of a real recording with its obstacles, destinations and groups."""
    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.plots import plot_scene

    root = data_root_of(args)
    try:
        scene = load_scene(root, args.scene)
        recording = scene.recording(args.recording)
        first, last = args.frames
        out = plot_scene(recording, first, last, args.out)
    except (SceneUnavailableError, KeyError, ValueError) as error:
        raise CommandError(with_flags(str(error).strip("'\""),
                                      {"first_frame, last_frame": "--frames"})) from error
    print(f"wrote {out}")


def register(commands: Any) -> None:
    """Add this module's subcommands to ``commands`` (argparse subparsers)."""
    case = commands.add_parser(
        "plot-case", help="the paper's case study: trajectories and one pedestrian's forces",
        description="Real, SFMGNet-predicted and SFMG-simulated trajectories of the listed "
                    "pedestrians from the window (observed inside --frames) that holds most "
                    "of them, and the four forces and total on --focus over the 12 predicted "
                    "steps, predicted beside simulated.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    case.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    case.add_argument("--scene", default="eth")
    case.add_argument("--frames", type=frame_range, default=(4630, 4880),
                      help="FIRST:LAST frames the observation must lie in")
    case.add_argument("--ids", type=_id_range, default=list(range(84, 92)),
                      help="pedestrians to draw, e.g. 84-91")
    case.add_argument("--focus", type=int, default=85, help="pedestrian whose forces to draw")
    case.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    case.add_argument("--out", type=Path, default=Path("case_trajectories.png"))
    case.add_argument("--out-forces", type=Path, default=Path("case_forces.png"))
    case.set_defaults(handler=cmd_plot_case)

    plan = commands.add_parser(
        "plot-plan", help="a recorded scene with one pedestrian replaced by a planned robot",
        description="The target with the most neighbours within 4 m becomes a robot that "
                    "follows its real future turned by --turn-deg; the others are predicted "
                    "without the plan (the robot predicted like anyone) and with it.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    plan.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    plan.add_argument("--scene", default="zara01")
    plan.add_argument("--turn-deg", type=float, default=60.0,
                      help="turn of the robot's path from the pedestrian's real one [deg]")
    plan.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    plan.add_argument("--out", type=Path, default=Path("plan_effect.png"))
    plan.set_defaults(handler=cmd_plot_plan)

    forces = commands.add_parser(
        "plot-forces", help="draw each force against distance, real-trained beside "
                            "synthetic-trained, with the learned constants",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    forces.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    forces.add_argument("--synthetic-model", type=Path,
                        default=Path("models/sfmgnet-synthetic.pt"))
    forces.add_argument("--out", type=Path, default=Path("forces.png"), help="output PNG")
    forces.set_defaults(handler=cmd_plot_forces)

    interactions = commands.add_parser(
        "plot-interactions", help="each force of the real-data model against the distance "
                                  "and time to the closest approach, on real scenes",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    interactions.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    interactions.add_argument("--scenes", type=name_list, default=["eth", "zara01", "univ"])
    interactions.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    interactions.add_argument("--out", type=Path, default=Path("interactions.png"),
                              help="output PNG")
    interactions.set_defaults(handler=cmd_plot_interactions)

    plot_scene = commands.add_parser(
        "plot-scene", help="draw a stretch of a real scene over its reference image",
        description="Draw tracks, obstacles, destinations and groups of a frame range, over "
                    "reference.png through H.txt where present, else in world metres.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    plot_scene.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    plot_scene.add_argument("--scene", required=True, help="scene name, e.g. eth")
    plot_scene.add_argument("--recording", default=None,
                            help="recording of a multi-recording scene (univ: students01, "
                                 "students03); default the first")
    plot_scene.add_argument("--frames", type=frame_range, required=True,
                            help="FIRST:LAST frame numbers, both inclusive")
    plot_scene.add_argument("--out", type=Path, default=Path("scene.png"), help="output PNG")
    plot_scene.set_defaults(handler=cmd_plot_scene)
