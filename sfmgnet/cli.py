"""The ``sfmgnet`` command. Each subcommand imports what it needs when it runs, so ``--help``
works in a serving install without torch."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from sfmgnet import __version__
from sfmgnet.cli_train_real import add_real_arguments
from sfmgnet.contract import DEFAULT_GOAL_SOURCE, GOAL_SOURCES

logger = logging.getLogger("sfmgnet")


class CommandError(Exception):
    """A user-facing failure: printed as one line, exit status 1, no traceback."""


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _non_negative_float(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def cmd_simulate(args: argparse.Namespace) -> None:
    """Simulate the synthetic training crowd and save it."""
    try:
        from tqdm import tqdm

        from sfmgnet.config import CrowdConfig, SFMGParams
        from sfmgnet.sim.crowd import generate_crowd
    except ImportError as error:  # torch or tqdm missing: a serving-only install
        raise CommandError(f"simulate needs the 'train' extra ({error.name} is missing): "
                           "pip install 'sfmgnet[train]'") from error
    try:
        cfg = CrowdConfig(n_sims=args.sims, duration_s=args.seconds, dt_s=args.dt,
                          seed=args.seed)
        params = SFMGParams(noise_std=args.noise_std)
    except ValueError as error:
        raise CommandError(str(error)) from error

    def progress(steps: Sequence[int]) -> object:
        return tqdm(steps, desc=f"simulating {cfg.n_sims} runs", unit="step",
                    disable=args.quiet)

    started = time.perf_counter()
    crowd = generate_crowd(cfg, params, progress=progress)
    simulated = time.perf_counter()
    crowd.save(args.out)
    saved = time.perf_counter()
    agents = crowd.agent_mask.sum()
    arrived = (crowd.arrived_step[crowd.agent_mask] >= 0).mean()
    runs_all_arrived = ((crowd.arrived_step >= 0) | ~crowd.agent_mask).all(axis=1).mean()
    print(f"wrote {args.out}: {crowd.n_runs} runs, {agents} agents, {cfg.n_steps} steps of "
          f"{cfg.dt_s} s")
    print(f"agents at their goal by the end: {arrived:.1%}; runs where all arrived: "
          f"{runs_all_arrived:.1%}")
    print(f"split (train/dev/test runs): {len(crowd.runs_in('train'))}/"
          f"{len(crowd.runs_in('dev'))}/{len(crowd.runs_in('test'))}")
    print(f"time: simulate {simulated - started:.1f} s, save {saved - simulated:.1f} s")
    print(f"content sha256: {crowd.metadata['content_sha256']}")


def cmd_plot_sim(args: argparse.Namespace) -> None:
    """Draw one run of a synthetic crowd file."""
    try:
        from sfmgnet.plots import plot_simulation_run
        from sfmgnet.sim.crowd import SyntheticCrowd
    except ImportError as error:
        raise CommandError(f"plot-sim needs the 'plot' extra ({error.name} is missing): "
                           "pip install 'sfmgnet[plot]'") from error
    if not Path(args.data).is_file():
        raise CommandError(f"--data: no such file: {args.data} (make one with "
                           "`sfmgnet simulate --out ...`)")
    try:
        crowd = SyntheticCrowd.load(args.data)
        out = plot_simulation_run(crowd, args.run, args.out)
    except (ValueError, IndexError) as error:
        raise CommandError(f"{error}") from error
    print(f"wrote {out}")


def _frame_range(text: str) -> tuple[int, int]:
    try:
        first, last = (int(part) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FIRST:LAST frame numbers, got {text!r}"
                                         ) from None
    if last < first:
        raise argparse.ArgumentTypeError(f"last frame {last} is before first frame {first}")
    return first, last


def _name_list(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _data_root(args: argparse.Namespace) -> Path:
    from sfmgnet.data import resolve_data_root

    try:
        return resolve_data_root(args.data_root)
    except FileNotFoundError as error:
        raise CommandError(str(error)) from error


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
    from sfmgnet.evaluate.harness import evaluate, format_collision_table, format_table
    from sfmgnet.evaluate.predictors import baseline_predictors
    from sfmgnet.evaluate.windows import scene_windows

    root = _data_root(args)
    teacher_forced = args.protocol == "teacher-forced"
    if teacher_forced:
        from sfmgnet.evaluate.teacher_forced import TeacherForcedConstantVelocity

        known: dict[str, object] = {"cv": TeacherForcedConstantVelocity()}
    else:
        known = dict(baseline_predictors())
    from sfmgnet.evaluate.network_predictor import ALL_SUFFIXES

    families = {"sfmgnet": args.model, "sfmgnet-synthetic": args.synthetic_model}
    network_names = {prefix + suffix: prefix for prefix in families for suffix in ALL_SUFFIXES}
    all_names = [*network_names, "sfmgnet-onnx"]
    seen: dict[str, list[str]] = {}
    for prefix in dict.fromkeys(network_names[n] for n in args.predictors if n in network_names):
        from sfmgnet.evaluate.network_predictor import network_predictors, training_scenes

        try:
            known.update(network_predictors(families[prefix], args.goal_source, teacher_forced,
                                            prefix))
        except (FileNotFoundError, ValueError) as error:
            flag = "--model" if prefix == "sfmgnet" else "--synthetic-model"
            raise CommandError(f"{flag}: {error}") from error
        for suffix in ALL_SUFFIXES:
            seen[prefix + suffix] = training_scenes(families[prefix])
    if "sfmgnet-onnx" in args.predictors and not teacher_forced:
        from sfmgnet.engine import Engine
        from sfmgnet.evaluate.network_predictor import SFMGNetONNXPredictor

        try:
            engine = Engine(args.onnx_model, threads=2, warm_up=False)
        except (FileNotFoundError, ValueError) as error:
            raise CommandError(f"--onnx-model: {error}") from error
        known["sfmgnet-onnx"] = SFMGNetONNXPredictor(
            engine, goal_source=args.goal_source or engine.card.get("goal_source",
                                                                    DEFAULT_GOAL_SOURCE))
        seen["sfmgnet-onnx"] = list(engine.card.get("training_scenes", []))
    if unknown := [name for name in args.predictors if name not in known]:
        names = list(known) + [n for n in all_names if n not in known]
        raise CommandError(f"--predictors: unknown {', '.join(unknown)} under the "
                           f"{args.protocol} protocol; known: {', '.join(names)}")
    scenes, unavailable = {}, []
    for name in [n for n in args.scenes if n != "none"]:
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
    results = evaluate(scenes, [known[name] for name in args.predictors])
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
    if any(results["seen_in_training"].values()):
        print("* seen in training: " + "; ".join(
            f"{name} on {', '.join(found)}" for name, found in results["seen_in_training"].items()
            if found) + " (not a forecast of an unseen scene)")
    if unavailable:
        print(f"unavailable under {root}: {', '.join(unavailable)}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {args.json}")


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
        root = _data_root(args)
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


def cmd_plot_case(args: argparse.Namespace) -> None:
    """The paper's case study: real, predicted and SFMG-simulated trajectories, and one
    pedestrian's forces over time."""
    import numpy as np

    from sfmgnet.data import SceneUnavailableError, load_scene
    from sfmgnet.evaluate.network_predictor import network_predictors
    from sfmgnet.evaluate.predictors import SFMGBaseline
    from sfmgnet.evaluate.windows import OBS_STEPS, scene_windows
    from sfmgnet.plots import plot_case

    root = _data_root(args)
    try:
        windows = scene_windows(load_scene(root, args.scene))
        predictor = network_predictors(args.model)["sfmgnet"]
    except (SceneUnavailableError, FileNotFoundError, ValueError) as error:
        raise CommandError(str(error)) from error
    first, last = args.frames
    stride = np.diff(np.unique(windows.start_frame)).min() if windows.n_scenes > 1 else 1
    now = windows.start_frame + (OBS_STEPS - 1) * stride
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
        raise CommandError(str(error)) from error
    print(f"scene observed from frame {batch.start_frame[0]}; wrote {figures[0]} and "
          f"{figures[1]}")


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

    root = _data_root(args)
    try:
        scene = load_scene(root, args.scene)
        recording = scene.recording(args.recording)
        first, last = args.frames
        out = plot_scene(recording, first, last, args.out)
    except (SceneUnavailableError, KeyError, ValueError) as error:
        raise CommandError(str(error).strip("'\"")) from error
    print(f"wrote {out}")


def cmd_train(args: argparse.Namespace) -> None:
    """Staged training of SFMGNet on a synthetic crowd, or (``--real-scenes``) the calibrated
    model on real tracks."""
    if args.real_scenes is not None:
        from sfmgnet.cli_train_real import cmd_train_real

        return cmd_train_real(args, CommandError, _data_root(args))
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
        raise CommandError(str(error)) from error
    print(f"wrote {args.out}/sfmgnet.pt ({card['parameters']} parameters) and its card")
    print("| module | epochs | dev MSE | test MSE | paper's test MSE |")
    print("|---|---|---|---|---|")
    for stage, row in card["stages"].items():
        print(f"| {stage} | {row['epochs']} | {row['dev_mse']:.4f} | {row['test_mse']:.4f} | "
              f"{row['paper_test_mse']:.4f} |")
    print(f"time: {card['seconds']['total']:.0f} s")


def cmd_export(args: argparse.Namespace) -> None:
    """Export the whole rollout to ONNX, check parity against torch, write the model card."""
    import json

    try:
        from model_export.onnx_export import OPSET, RolloutGraph, export_rollout
        from model_export.parity import compare, random_batches
    except ImportError as error:
        raise CommandError(f"export needs the 'train' extra ({error.name} is missing)") from error
    from sfmgnet.engine import Engine, card_path_for, file_sha256
    from sfmgnet.evaluate.network_predictor import network_inputs
    from sfmgnet.evaluate.network_predictor import training_card as read_training_card
    from sfmgnet.nn.weights import load_network

    if not args.model.is_file():
        raise CommandError(f"--model: no such file: {args.model}")
    if args.out.suffix != ".onnx":
        raise CommandError(f"--out: {args.out} must end in .onnx (its card is the .json beside)")
    training_card = read_training_card(args.model)
    goal_source = args.goal_source or training_card.get("goal_source", DEFAULT_GOAL_SOURCE)
    try:
        metadata = export_rollout(args.model, args.out, training_card, args.evaluate_every)
    except ValueError as error:
        raise CommandError(str(error)) from error
    from sfmgnet.engine_contract import contract_description

    net = load_network(args.model)
    card = {
        "model": "sfmgnet",
        "architecture": net.architecture,
        "version": metadata["version"],
        "onnx": args.out.name,
        "onnx_sha256": file_sha256(args.out),
        "weights": str(args.model),
        "weights_sha256": metadata["weights_sha256"],
        "training_data_sha256": metadata["training_data_sha256"],
        "opset": OPSET,
        "nodes": metadata["nodes"],
        "evaluate_every": args.evaluate_every,
        "network_update_s": float(metadata["network_update_s"]),
        "contract": contract_description(net.window_steps),
        "training_scenes": training_card.get("training_scenes", []),
        "training": ({name: {k: v for k, v in row.items() if k.endswith("mse")}
                      for name, row in training_card.get("stages", {}).items()}
                     if "stages" in training_card else training_card.get("validation", {})),
        "constants": training_card.get("constants", {}),
        "goal_source": goal_source,
        "parity": {},
    }
    card_path = card_path_for(args.out)
    card_path.write_text(json.dumps(card, indent=2) + "\n")
    engine = Engine(args.out, warm_up=False)
    graph = RolloutGraph(net, evaluate_every=args.evaluate_every)
    parity = {"random": compare(graph, engine, random_batches(
        args.parity_scenes, args.seed, window_steps=net.window_steps))}
    logger.info("parity on %d random scenes: %s", args.parity_scenes, parity["random"])
    if args.parity_scene != "none":
        from sfmgnet.config import GoalConfig
        from sfmgnet.data import SceneUnavailableError, load_scene
        from sfmgnet.evaluate.windows import scene_windows

        try:
            windows = scene_windows(load_scene(_data_root(args), args.parity_scene))
        except SceneUnavailableError as error:
            raise CommandError(str(error)) from error
        inputs = network_inputs(windows, GoalConfig(), goal_source,
                                window_steps=net.window_steps)
        chunks = [{k: (v if k == "module_mask" else v[i:i + 256]) for k, v in inputs.items()}
                  for i in range(0, windows.n_scenes, 256)]
        parity[args.parity_scene] = {**compare(graph, engine, chunks),
                                     "windows": windows.n_windows}
    card["parity"] = parity
    card_path.write_text(json.dumps(card, indent=2) + "\n")
    worst = max(max(p["positions_m"], p["forces_mps2"]) for p in parity.values())
    print(f"wrote {args.out} ({metadata['nodes']} nodes) and {card_path}")
    for name, row in parity.items():
        print(f"parity {name}: {row['scenes']} scenes, max |ORT - torch| positions "
              f"{row['positions_m']:.2e} m, forces {row['forces_mps2']:.2e} m/s²")
    if worst > args.tolerance:
        raise CommandError(f"parity: largest difference {worst:.2e} exceeds --tolerance "
                           f"{args.tolerance:.0e}")


#: The ``serve`` flag of each setting it sets (service/settings.py).
SERVE_FLAGS = {"model_path": "--model", "api_keys_file": "--api-keys-file",
               "workers": "--workers", "grpc_port": "--grpc-port",
               "session_store": "--session-store", "engine_cpu": "--engine-cpu",
               "grpc_host": "--host"}


def settings_error(error: Any) -> CommandError:
    """A pydantic ValidationError of the service settings, in terms of ``serve``'s flags."""
    lines = []
    for item in error.errors():
        message = str(item.get("msg", "invalid")).removeprefix("Value error, ")
        field = str(item["loc"][0]) if item.get("loc") else message.split(":", 1)[0]
        flag = SERVE_FLAGS.get(field, field)
        lines.append(f"{flag}: {message.removeprefix(field + ': ')}")
    return CommandError("; ".join(lines))


def engine_cpu_of(option: str) -> int | None:
    """``--engine-cpu`` of one serving process (:func:`service.settings.parse_engine_cpu`).

    Raises:
        CommandError: not 'auto', 'none' or one of this process's CPUs leaving another free.
    """
    from service.settings import parse_engine_cpu

    try:
        return parse_engine_cpu(option)
    except ValueError as error:
        raise CommandError(f"--engine-cpu: {error}") from None


def cmd_serve(args: argparse.Namespace) -> None:
    """Serve the exported model over HTTP (the only place the library starts the service)."""
    from pydantic import ValidationError

    from service.server import run
    from service.settings import Settings

    if not args.model.is_file():
        raise CommandError(f"--model: no such file: {args.model} (run `sfmgnet export`)")
    try:  # the flags win over SFMGNET_* (the settings check them all)
        settings = Settings(model_path=args.model, api_keys_file=args.api_keys_file,
                            workers=args.workers, session_store=args.session_store,
                            grpc_port=args.grpc_port, grpc_host=args.host,
                            engine_cpu=args.engine_cpu)
    except ValidationError as error:
        raise settings_error(error) from None
    run(settings, args.host, args.port)


def cmd_openapi(args: argparse.Namespace) -> None:
    """Write the app's OpenAPI schema (the committed openapi.yaml)."""
    import yaml

    from service.app import create_app

    schema = create_app().openapi()
    args.out.write_text(yaml.safe_dump(schema, sort_keys=False, allow_unicode=True))
    print(f"wrote {args.out}")


def cmd_replay(args: argparse.Namespace) -> None:
    """Stream a real scene into a service session and score its predictions."""
    import json

    import httpx

    from clients.http_client import SFMGNetAPIError, SFMGNetClient
    from clients.replay import plot_replay, recording_frames, replay
    from sfmgnet.data import SceneUnavailableError, load_scene

    try:
        recording = load_scene(_data_root(args), args.scene).recording(args.recording)
    except (SceneUnavailableError, KeyError) as error:
        raise CommandError(str(error).strip("'\"")) from error
    logging.getLogger("httpx").setLevel(logging.WARNING)  # not one line per snapshot
    first, last = args.frames if args.frames else (None, None)
    frames = recording_frames(recording, first, last, frame_id=f"{args.scene}_world")
    if not frames:
        raise CommandError("--frames: no annotated frame in that range")
    session_id = args.session_id or f"replay-{args.scene}-{int(time.time())}"
    with SFMGNetClient(args.url, api_key=args.api_key, timeout_s=30.0) as client:
        try:
            result = replay(client, frames, session_id, args.speed)
            client.delete_session(session_id)
        except SFMGNetAPIError as error:
            raise CommandError(f"server refused: {error}") from error
        except httpx.TransportError as error:
            raise CommandError(f"--url {args.url}: {error}") from error
    summary = result.summary()
    print(f"replayed {len(frames)} frames of {args.scene} in {summary['seconds']:.1f} s: "
          f"{summary['predictions']} predictions, {summary['scored']} scored")
    if summary["scored"]:
        print(f"ADE {summary['ade']:.3f} m, FDE {summary['fde']:.3f} m")
    if args.out:
        try:
            print(f"wrote {plot_replay(frames, result, args.out)}")
        except ImportError:
            logger.warning("matplotlib is missing (the 'plot' extra): no plot")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sfmgnet",
        description="SFMGNet: pedestrian trajectory prediction with a social force model with "
                    "groups approximated by a modular neural network.",
    )
    parser.add_argument("--version", action="version", version=f"sfmgnet {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    simulate = commands.add_parser(
        "simulate", help="simulate the synthetic training crowd (crossing passageways)",
        description="Simulate independent SFMG runs in the crossing-passageways environment "
                    "and save positions, velocities, goals, groups and every force component "
                    "to one .npz file with a 50/25/25 train/dev/test split by run.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    simulate.add_argument("--sims", type=_positive_int, default=1000, help="number of runs")
    simulate.add_argument("--seconds", type=_positive_float, default=30.0,
                          help="simulated duration of each run [s]")
    simulate.add_argument("--dt", type=_positive_float, default=0.1,
                          help="integration and recording step [s]")
    simulate.add_argument("--seed", type=int, default=0, help="root random seed")
    simulate.add_argument("--noise-std", type=_non_negative_float, default=0.0,
                          help="std of each component of the fluctuation force xi [m/s^2]")
    simulate.add_argument("--out", type=Path, default=Path("data/synthetic.npz"),
                          help="output .npz file")
    simulate.add_argument("--quiet", action="store_true", help="no progress bar")
    simulate.set_defaults(handler=cmd_simulate)

    plot_sim = commands.add_parser(
        "plot-sim", help="draw one run of a synthetic crowd",
        description="Draw walls, trajectories, groups and goals of one simulation run.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    plot_sim.add_argument("--data", type=Path, default=Path("data/synthetic.npz"),
                          help="synthetic crowd file from `sfmgnet simulate`")
    plot_sim.add_argument("--run", type=int, default=0, help="index of the run to draw")
    plot_sim.add_argument("--out", type=Path, default=Path("sim.png"), help="output PNG")
    plot_sim.set_defaults(handler=cmd_plot_sim)

    data_root_help = "OpenTraj-layout data root (default: $SFMGNET_DATA)"
    evaluate = commands.add_parser(
        "evaluate", help="evaluate predictors on real scenes (ETH/UCY)",
        description="Every window of 8 observed and 12 predicted 0.4 s steps at which the "
                    "target is annotated throughout; ADE/FDE over targets, near-collision "
                    "rates over every pedestrian of each window.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    evaluate.add_argument("--data-root", type=Path, default=None, help=data_root_help)
    evaluate.add_argument("--scenes", type=_name_list, default=["eth", "zara01", "univ"],
                          help="comma-separated scene names (eth, hotel, zara01, zara02, univ; "
                               "'none' for only --synthetic)")
    evaluate.add_argument("--predictors", type=_name_list, default=["cv", "cv3", "sfmg"],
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
    evaluate.add_argument("--onnx-model", type=Path, default=Path("models/sfmgnet.onnx"),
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
    evaluate.add_argument("--json", type=Path, default=None, help="write the results here")
    evaluate.set_defaults(handler=cmd_evaluate)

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
    train.add_argument("--resume", action="store_true", help="continue from --checkpoint")
    train.add_argument("--batch-size", type=_positive_int, default=16)
    train.add_argument("--max-epochs", type=_positive_int, default=6,
                       help="upper bound per stage (early stopping on dev)")
    train.add_argument("--max-train-samples", type=_positive_int, default=200_000)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--annotation-noise", type=_non_negative_float, default=None,
                       help="make windows as at inference: 0.4 s samples with this position "
                            "noise std [m], interpolated to 0.1 s (default: the simulator's "
                            "exact 0.1 s positions)")
    train.add_argument("--recombination-lr", type=_positive_float, default=1e-3,
                       help="Adam learning rate of the recombination (the paper: 0.1)")
    train.add_argument("--stages", type=_name_list,
                       default=["goal", "obstacle", "pedestrian", "group", "recombination"],
                       help="stages to train, in order")
    train.add_argument("--init", type=Path, default=None,
                       help="start from these weights; the --stages are re-initialised "
                            "(with --real-scenes: the synthetic-trained weights whose modules "
                            "the calibrated model starts from)")
    train.add_argument("--quiet", action="store_true", help="no progress bars")
    add_real_arguments(train, _name_list, _positive_int, _positive_float, _non_negative_float)
    train.set_defaults(handler=cmd_train)

    goals = commands.add_parser(
        "goals-eval", help="how well the IMM estimates the goal direction",
        description="Angular error between e_alpha at the last observed step and the direction "
                    "to the true position 12 steps (4.8 s) later, for the IMM (with and "
                    "without the scene's destinations) and the last observed heading.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    goals.add_argument("--data-root", type=Path, default=None, help=data_root_help)
    goals.add_argument("--scenes", type=_name_list, default=["eth", "zara01", "univ"],
                       help="comma-separated real scenes")
    goals.add_argument("--synthetic", type=Path, default=None,
                       help="also a synthetic crowd file (from `sfmgnet simulate`)")
    goals.add_argument("--split", choices=("train", "dev", "test"), default="test",
                       help="split of the synthetic crowd")
    goals.add_argument("--json", type=Path, default=None, help="write the results here")
    goals.set_defaults(handler=cmd_goals_eval)

    export = commands.add_parser(
        "export", help="export the whole rollout to ONNX with its model card",
        description="One ONNX graph (features, modules, recombination, 48 integration steps) "
                    "from the torch weights, checked against torch on random scenes and every "
                    "window of a real scene; the card (.json beside the .onnx) records hashes, "
                    "the input contract and the parity.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    export.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    export.add_argument("--out", type=Path, default=Path("models/sfmgnet.onnx"))
    export.add_argument("--data-root", type=Path, default=None, help=data_root_help)
    export.add_argument("--parity-scenes", type=_positive_int, default=1000,
                        help="random scenes for the parity check")
    export.add_argument("--parity-scene", default="eth",
                        help="real scene whose every window is checked too ('none' to skip)")
    export.add_argument("--goal-source", choices=GOAL_SOURCES, default=None,
                        help="goal direction used for the real-scene parity and named in the "
                             "card, which the service then uses (default: the training "
                             f"card's, else {DEFAULT_GOAL_SOURCE})")
    export.add_argument("--tolerance", type=_positive_float, default=1e-4,
                        help="largest allowed |ORT - torch| [m and m/s²]")
    export.add_argument("--seed", type=int, default=0)
    export.add_argument("--evaluate-every", type=int, choices=(1, 2, 4), default=1,
                        help="internal 0.1 s steps per network evaluation: 1 as trained; 4 "
                             "once per 0.4 s output step with the accelerations held, about "
                             "4x faster and a little less accurate (docs/benchmarks.md)")
    export.set_defaults(handler=cmd_export)

    serve = commands.add_parser(
        "serve", help="serve the exported model over HTTP (Swagger UI at /docs)",
        description="The REST service: sessions with IMM goal state, stateless and batch "
                    "prediction, model card, health, Prometheus metrics. Auth: set "
                    "SFMGNET_API_KEYS or --api-keys-file.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--model", type=Path, default=Path("models/sfmgnet.onnx"))
    serve.add_argument("--api-keys-file", type=Path, default=None,
                       help="bearer tokens, one per line")
    serve.add_argument("--workers", type=int, default=1,
                       help="worker processes (more than 1 needs the Redis session store)")
    serve.add_argument("--grpc-port", type=int, default=None,
                       help="also serve gRPC (sfmgnet.v1.Predictor, health, reflection) here")
    serve.add_argument("--session-store", default="memory",
                       help="'memory' (one process) or a Redis URL shared by every worker and "
                            "replica, e.g. redis://127.0.0.1:6379/0")
    serve.add_argument("--engine-cpu", default="auto",
                       help="run the engine's worker thread on this CPU and the event loop on "
                            "the others: 'auto' (the last CPU, with one worker on two or more "
                            "CPUs), 'none', or a CPU number")
    serve.set_defaults(handler=cmd_serve)

    replay_cmd = commands.add_parser(
        "replay", help="stream a real scene into a running service and score it",
        description="Sends every annotated frame of a recording as a snapshot of one session "
                    "(real time, or --speed N times it; 0: as fast as possible), then prints "
                    "ADE/FDE of the predictions made with 8 frames seen and 12 to come.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    replay_cmd.add_argument("--scene", default="eth")
    replay_cmd.add_argument("--recording", default=None)
    replay_cmd.add_argument("--frames", type=_frame_range, default=None,
                            help="FIRST:LAST frames (default: the whole recording)")
    replay_cmd.add_argument("--url", default="http://127.0.0.1:8000")
    replay_cmd.add_argument("--api-key", default=None)
    replay_cmd.add_argument("--speed", type=_non_negative_float, default=1.0)
    replay_cmd.add_argument("--session-id", default=None)
    replay_cmd.add_argument("--data-root", type=Path, default=None, help=data_root_help)
    replay_cmd.add_argument("--out", type=Path, default=Path("replay.png"))
    replay_cmd.add_argument("--json", type=Path, default=None)
    replay_cmd.set_defaults(handler=cmd_replay)

    openapi = commands.add_parser("openapi", help="write the service's OpenAPI schema",
                                  formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    openapi.add_argument("--out", type=Path, default=Path("openapi.yaml"))
    openapi.set_defaults(handler=cmd_openapi)

    case = commands.add_parser(
        "plot-case", help="the paper's case study: trajectories and one pedestrian's forces",
        description="Real, SFMGNet-predicted and SFMG-simulated trajectories of the listed "
                    "pedestrians from the window (observed inside --frames) that holds most "
                    "of them, and the four forces and total on --focus over the 12 predicted "
                    "steps, predicted beside simulated.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    case.add_argument("--data-root", type=Path, default=None, help=data_root_help)
    case.add_argument("--scene", default="eth")
    case.add_argument("--frames", type=_frame_range, default=(4630, 4880),
                      help="FIRST:LAST frames the observation must lie in")
    case.add_argument("--ids", type=_id_range, default=list(range(84, 92)),
                      help="pedestrians to draw, e.g. 84-91")
    case.add_argument("--focus", type=int, default=85, help="pedestrian whose forces to draw")
    case.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    case.add_argument("--out", type=Path, default=Path("case_trajectories.png"))
    case.add_argument("--out-forces", type=Path, default=Path("case_forces.png"))
    case.set_defaults(handler=cmd_plot_case)

    forces = commands.add_parser(
        "plot-forces", help="draw each force against distance, real-trained beside "
                            "synthetic-trained, with the learned constants",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    forces.add_argument("--model", type=Path, default=Path("models/sfmgnet.pt"))
    forces.add_argument("--synthetic-model", type=Path,
                        default=Path("models/sfmgnet-synthetic.pt"))
    forces.add_argument("--out", type=Path, default=Path("forces.png"), help="output PNG")
    forces.set_defaults(handler=cmd_plot_forces)

    plot_scene = commands.add_parser(
        "plot-scene", help="draw a stretch of a real scene over its reference image",
        description="Draw tracks, obstacles, destinations and groups of a frame range, over "
                    "reference.png through H.txt where present, else in world metres.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    plot_scene.add_argument("--data-root", type=Path, default=None, help=data_root_help)
    plot_scene.add_argument("--scene", required=True, help="scene name, e.g. eth")
    plot_scene.add_argument("--recording", default=None,
                            help="recording of a multi-recording scene (univ: students01, "
                                 "students03); default the first")
    plot_scene.add_argument("--frames", type=_frame_range, required=True,
                            help="FIRST:LAST frame numbers, both inclusive")
    plot_scene.add_argument("--out", type=Path, default=Path("scene.png"), help="output PNG")
    plot_scene.set_defaults(handler=cmd_plot_scene)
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
