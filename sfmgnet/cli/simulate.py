"""``sfmgnet simulate`` and ``plot-sim``: the synthetic training crowd."""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sfmgnet.cli.common import (
    CommandError,
    non_negative_float,
    positive_float,
    positive_int,
)

logger = logging.getLogger("sfmgnet")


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


def register(commands: Any) -> None:
    """Add this module's subcommands to ``commands`` (argparse subparsers)."""
    simulate = commands.add_parser(
        "simulate", help="simulate the synthetic training crowd (crossing passageways)",
        description="Simulate independent SFMG runs in the crossing-passageways environment "
                    "and save positions, velocities, goals, groups and every force component "
                    "to one .npz file with a 50/25/25 train/dev/test split by run.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    simulate.add_argument("--sims", type=positive_int, default=1000, help="number of runs")
    simulate.add_argument("--seconds", type=positive_float, default=30.0,
                          help="simulated duration of each run [s]")
    simulate.add_argument("--dt", type=positive_float, default=0.1,
                          help="integration and recording step [s]")
    simulate.add_argument("--seed", type=int, default=0, help="root random seed")
    simulate.add_argument("--noise-std", type=non_negative_float, default=0.0,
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
