"""``sfmgnet replay``, ``export-bag`` and ``plot-bag``: recordings streamed into a running
service (an OpenTraj scene, or a ROS 2 bag of tracked people with the answers written as a
bag), a scene written as a bag, a predictions bag drawn."""

from __future__ import annotations

import argparse
import json
import logging
import re
import time
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    DATA_ROOT_HELP,
    CommandError,
    data_root_of,
    frame_range,
    non_negative_float,
    positive_float,
    positive_int,
    with_flags,
)

logger = logging.getLogger("sfmgnet")
#: A session id is a URL path segment: RFC 3986's unreserved characters (the service may
#: limit it further, e.g. its length, and names ``session_id`` when it does).
UNRESERVED = "A-Za-z0-9._~-"
#: The flag of each parameter the bag modules name in their errors.
BAG_FLAGS = {"bag": "--bag", "topic": "--topic", "write_bag": "--write-bag", "out": "OUT",
             "rate_hz": "--rate", "url": "--url", "grpc": "--grpc",
             "session_id": "--session-id"}


def default_session_id(bag: Path) -> str:
    """``replay-<bag name>-<unix time>``, the name cut to :data:`UNRESERVED` characters and to
    40 of them."""
    name = re.sub(f"[^{UNRESERVED}]", "-", bag.name.removesuffix(".mcap").removesuffix(".db3"))
    return f"replay-{name[:40]}-{int(time.time())}"


def _ros_extra() -> None:
    try:
        import rosbags  # noqa: F401
    except ImportError:
        raise CommandError("the ROS 2 bag tools need the 'ros' extra: pip install "
                           "'sfmgnet[ros]'") from None


def _recording(args: argparse.Namespace) -> Any:
    from sfmgnet.data import SceneUnavailableError, load_scene

    try:
        return load_scene(data_root_of(args), args.scene).recording(args.recording)
    except (SceneUnavailableError, KeyError) as error:
        raise CommandError(str(error).strip("'\"")) from error


def cmd_replay(args: argparse.Namespace) -> None:
    """Stream a real scene or a ROS 2 bag into a service session."""
    logging.getLogger("httpx").setLevel(logging.WARNING)  # not one line per snapshot
    if args.session_id is not None and not re.fullmatch(f"[{UNRESERVED}]+", args.session_id):
        raise CommandError(f"--session-id: {args.session_id!r} is a URL path segment: letters, "
                           "digits and . _ ~ - only")
    if args.bag is not None:
        _replay_bag(args)
        return
    bag_only = [flag for flag, given in (("--topic", args.topic), ("--write-bag", args.write_bag),
                                         ("--grpc", args.grpc), ("--modes", args.modes != 1))
                if given]
    if bag_only:
        raise CommandError(f"{', '.join(bag_only)}: only with --bag")
    _replay_scene(args)


def _replay_scene(args: argparse.Namespace) -> None:
    import httpx

    from clients.http_client import SFMGNetAPIError, SFMGNetClient
    from clients.replay import plot_replay, recording_frames, replay

    scene = args.scene or "eth"
    args.scene = scene
    recording = _recording(args)
    first, last = args.frames if args.frames else (None, None)
    frames = recording_frames(recording, first, last, frame_id=f"{scene}_world")
    if not frames:
        raise CommandError("--frames: no annotated frame in that range")
    session_id = args.session_id or f"replay-{scene}-{int(time.time())}"
    with SFMGNetClient(args.url, api_key=args.api_key, timeout_s=30.0) as client:
        try:
            result = replay(client, frames, session_id, args.speed)
            client.delete_session(session_id)
        except SFMGNetAPIError as error:
            raise CommandError(f"server refused: {error}") from error
        except httpx.TransportError as error:
            raise CommandError(f"--url {args.url}: {error}") from error
    summary = result.summary()
    print(f"replayed {len(frames)} frames of {scene} in {summary['seconds']:.1f} s: "
          f"{summary['predictions']} predictions, {summary['scored']} scored")
    if summary["scored"]:
        print(f"ADE {summary['ade']:.3f} m, FDE {summary['fde']:.3f} m")
    out = args.out or Path("replay.png")
    try:
        print(f"wrote {plot_replay(frames, result, out)}")
    except ImportError:
        logger.warning("matplotlib is missing (the 'plot' extra): no plot")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")


def _replay_bag(args: argparse.Namespace) -> None:
    _ros_extra()
    from clients.ros.replay import report, run_bag_replay
    from clients.ros.sessions import ServiceError
    from clients.ros.types import BagError

    if args.scene or args.recording or args.frames or args.out:
        raise CommandError("--scene, --recording, --frames, --out: not with --bag")
    if args.topic is None:
        raise CommandError("--topic: required with --bag (the topic of tracked people)")
    session_id = args.session_id or default_session_id(args.bag)
    try:
        result = run_bag_replay(args.bag, args.topic, session_id, url=args.url,
                                grpc_target=args.grpc, api_key=args.api_key,
                                speed=args.speed, modes=args.modes, write_bag=args.write_bag)
    except (BagError, ServiceError) as error:
        raise CommandError(with_flags(str(error), BAG_FLAGS)) from None
    for line in report(result, args.topic):
        print(line)
    if args.json:
        args.json.write_text(json.dumps(result.summary(), indent=2) + "\n")


def cmd_export_bag(args: argparse.Namespace) -> None:
    """Write a real scene as a ROS 2 bag of people_msgs/People."""
    _ros_extra()
    from rosbags.rosbag2 import StoragePlugin

    from clients.replay import recording_frames
    from clients.ros.export import export_bag, resampled_frames
    from clients.ros.types import BagError

    recording = _recording(args)
    if args.rate is None:
        first, last = args.frames if args.frames else (None, None)
        frames = recording_frames(recording, first, last, frame_id=args.frame_id)
    else:
        if args.frames:
            raise CommandError("--frames: not with --rate (the grid spans the recording)")
        frames = resampled_frames(recording, args.rate, frame_id=args.frame_id)
    if not frames:
        raise CommandError("--frames: no annotated frame in that range")
    storage = StoragePlugin.MCAP if args.storage == "mcap" else StoragePlugin.SQLITE3
    try:
        count = export_bag(frames, args.out, args.topic, storage)
    except BagError as error:
        raise CommandError(with_flags(str(error), BAG_FLAGS)) from None
    span = frames[-1].timestamp_s - frames[0].timestamp_s
    print(f"wrote {args.out}: {count} people_msgs/People on {args.topic} ({args.storage}), "
          f"{span:.1f} s of {args.scene}")


def cmd_plot_bag(args: argparse.Namespace) -> None:
    """Draw one moment of a predictions bag from its own messages."""
    _ros_extra()
    from clients.ros.plot import plot_bag
    from clients.ros.types import BagError

    try:
        print(f"wrote {plot_bag(args.bag, args.out, args.at, args.topic)}")
    except BagError as error:
        raise CommandError(with_flags(str(error), BAG_FLAGS)) from None
    except ImportError:
        raise CommandError("plot-bag needs matplotlib (the 'plot' extra)") from None


def register(commands: Any) -> None:
    """Add this module's subcommands to ``commands`` (argparse subparsers)."""
    replay = commands.add_parser(
        "replay", help="stream a real scene or a ROS 2 bag into a running service",
        description="--scene: sends every annotated frame of a recording as a snapshot of one "
                    "session, then prints ADE/FDE of the predictions made with 8 frames seen "
                    "and 12 to come. --bag: sends each message of --topic (people_msgs/People, "
                    "spencer_tracking_msgs/TrackedPersons or geometry_msgs/PoseArray) at the "
                    "bag's own times, over HTTP or gRPC, and with --write-bag writes the input "
                    "topics and the answers (MarkerArray on /sfmgnet/markers, a Path per "
                    "person on /sfmgnet/paths) as an MCAP bag. Either way at real time, "
                    "--speed N times it, or 0: as fast as the service answers.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    source = replay.add_argument_group("what to replay (one of)")
    source.add_argument("--scene", default=None, help="an OpenTraj scene (default: eth)")
    source.add_argument("--bag", type=Path, default=None,
                        help="a ROS 2 bag: its folder, or a bare .mcap or .db3 file")
    replay.add_argument("--topic", default=None, help="with --bag: the topic of tracked people")
    replay.add_argument("--recording", default=None)
    replay.add_argument("--frames", type=frame_range, default=None,
                        help="FIRST:LAST frames (default: the whole recording)")
    replay.add_argument("--url", default="http://127.0.0.1:8000")
    replay.add_argument("--grpc", default=None, metavar="HOST:PORT",
                        help="with --bag: send over gRPC here instead of HTTP to --url")
    replay.add_argument("--api-key", default=None)
    replay.add_argument("--speed", type=non_negative_float, default=1.0)
    replay.add_argument("--modes", type=positive_int, default=1,
                        help="with --bag: futures per person; above 1 the markers draw the "
                             "other futures (each future costs about one more rollout)")
    replay.add_argument("--write-bag", type=Path, default=None, metavar="OUT",
                        help="with --bag: write the predictions bag here (a new folder)")
    replay.add_argument("--session-id", default=None)
    replay.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    replay.add_argument("--out", type=Path, default=None,
                        help="with --scene: the plot (default replay.png)")
    replay.add_argument("--json", type=Path, default=None, help="the summary as JSON")
    replay.set_defaults(handler=cmd_replay)

    export = commands.add_parser(
        "export-bag", help="write a real scene as a ROS 2 bag of people_msgs/People",
        description="One people_msgs/People per annotated frame (or every 1/--rate s, tracks "
                    "interpolated), stamped with the frame's time, groups as the tag 'group'.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    export.add_argument("out", type=Path, metavar="OUT", help="the bag folder to create")
    export.add_argument("--scene", default="eth")
    export.add_argument("--recording", default=None)
    export.add_argument("--frames", type=frame_range, default=None,
                        help="FIRST:LAST frames (default: the whole recording)")
    export.add_argument("--rate", type=positive_float, default=None, metavar="HZ",
                        help="resample every track to this rate (default: the annotation rate)")
    export.add_argument("--topic", default="/people")
    export.add_argument("--frame-id", default="map")
    export.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    export.add_argument("--data-root", type=Path, default=None, help=DATA_ROOT_HELP)
    export.set_defaults(handler=cmd_export_bag)

    plot = commands.add_parser(
        "plot-bag", help="draw one moment of a predictions bag from its own messages",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    plot.add_argument("bag", type=Path, help="a bag written by replay --write-bag")
    plot.add_argument("--at", type=float, default=None,
                      help="the moment [s of the bag's stamps] (default: the middle)")
    plot.add_argument("--topic", default="/people", help="the input topic of tracked people")
    plot.add_argument("--out", type=Path, default=Path("bag.png"))
    plot.set_defaults(handler=cmd_plot_bag)
