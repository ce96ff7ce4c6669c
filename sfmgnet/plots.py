"""Figures: a simulation run of a synthetic crowd, and a stretch of a real recording.

matplotlib (the ``plot`` extra) is imported here only, with the non-interactive Agg backend.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from sfmgnet.contract import NO_GROUP
from sfmgnet.data.base import Recording
from sfmgnet.data.opentraj_files import world_to_pixels
from sfmgnet.evaluate.predictors import Prediction
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.sim.crowd import SPLIT_NAMES, SyntheticCrowd

logger = logging.getLogger(__name__)

#: A reference image is used as background only if this share of the drawn annotations
#: project onto it.
MIN_SHARE_ON_IMAGE = 0.8


def plot_simulation_run(crowd: SyntheticCrowd, run: int, out: str | Path) -> Path:
    """Draw run ``run`` of ``crowd`` to ``out`` (PNG): walls, each agent's trajectory from its
    start (circle) to its goal (cross), group members in one colour joined at the start, and
    the obstacle circles if any.

    Raises:
        IndexError: ``run`` is not a run of the file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not 0 <= run < crowd.n_runs:
        raise IndexError(f"run must be in [0, {crowd.n_runs - 1}], got {run}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 7))
    for (x1, y1), (x2, y2) in crowd.segments[run][crowd.segment_mask[run]]:
        ax.plot([x1, x2], [y1, y2], color="black", linewidth=2.5, solid_capstyle="round")
    for x, y, radius in crowd.circles[run][crowd.circle_mask[run]]:
        ax.add_patch(plt.Circle((x, y), radius, color="dimgray"))
    tab10 = plt.get_cmap("tab10")
    # Red is kept for group members: the other agents cycle through tab10 without it.
    colours = [tab10(k) for k in range(10) if k != 3]
    agents = np.flatnonzero(crowd.agent_mask[run])
    group_ids = crowd.group_id[run]
    for slot in agents:
        active = crowd.active[run, :, slot]
        path = crowd.position[run, active, slot]
        in_group = group_ids[slot] != NO_GROUP
        colour = "crimson" if in_group else colours[slot % len(colours)]
        ax.plot(path[:, 0], path[:, 1], color=colour, linewidth=2.0 if in_group else 1.3,
                label=f"agent {slot}" + (f" (group {group_ids[slot]})" if in_group else ""))
        ax.plot(*path[0], "o", color=colour, markersize=6)
        ax.plot(*crowd.goal[run, slot], "x", color=colour, markersize=9, markeredgewidth=2)
    for group in np.unique(group_ids[agents][group_ids[agents] != NO_GROUP]):
        members = agents[group_ids[agents] == group]
        starts = crowd.position[run, 0, members]
        ax.plot(*np.vstack([starts, starts[:1]]).T, ":", color="crimson", linewidth=1)
    split = SPLIT_NAMES[int(crowd.split[run])]
    dt_s = crowd.dt_s
    ax.set_title(f"synthetic crowd, run {run} ({split} split): {len(agents)} agents, "
                 f"{crowd.position.shape[1] * dt_s:.0f} s at {dt_s} s\n"
                 "o start, x goal, red = group, dotted = group at the start", fontsize=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_scene(recording: Recording, first_frame: int, last_frame: int, out: str | Path,
               title: str = "") -> Path:
    """Draw the tracks of ``recording`` between two frames (both inclusive) with its obstacles,
    destinations and groups: over the reference image through the homography where both
    exist, else in world metres. This is the check that obstacles line up with the tracks.

    Raises:
        ValueError: no annotation in the frame range.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tracks = recording.tracks
    chosen = (tracks.frame >= first_frame) & (tracks.frame <= last_frame)
    if not chosen.any():
        raise ValueError(f"first_frame, last_frame: no annotation of {recording.name} between "
                         f"frames {first_frame} and {last_frame} (its frames span "
                         f"{tracks.frame.min()}..{tracks.frame.max()})")
    on_image = recording.homography is not None and recording.reference_image is not None
    image = plt.imread(recording.reference_image) if on_image else None
    note = ""
    if on_image:
        # Draw on the image only if the homography puts the tracks on it (students03's H.txt
        # does not: its tracks were re-centred after the homography was made).
        pixels = world_to_pixels(recording.homography, tracks.position[chosen])
        height, width = image.shape[:2]
        inside = ((pixels >= 0) & (pixels < [width, height])).all(axis=1).mean()
        if inside < MIN_SHARE_ON_IMAGE:
            on_image = False
            note = f" (H.txt puts only {inside:.0%} of the tracks on the image)"
            logger.warning("%s: %s; drawing in world metres", recording.name, note.strip(" ()"))

    def to_plot(world: np.ndarray) -> np.ndarray:
        if on_image:
            return world_to_pixels(recording.homography, world)
        return world

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(9, 7))
    if on_image:
        ax.imshow(image)
    for segment in recording.segments:
        xy = to_plot(np.linspace(segment[0], segment[1], 20))
        ax.plot(xy[:, 0], xy[:, 1], color="yellow", linewidth=2.5)
    for x, y, radius in recording.circles:
        angle = np.linspace(0, 2 * np.pi, 60)
        xy = to_plot(np.c_[x + radius * np.cos(angle), y + radius * np.sin(angle)])
        ax.plot(xy[:, 0], xy[:, 1], color="yellow", linewidth=2)
    if len(recording.destinations):
        xy = to_plot(recording.destinations)
        ax.plot(xy[:, 0], xy[:, 1], "*", color="magenta", markersize=14, label="destinations")
    group_of = {member: k for k, group in enumerate(recording.groups) for member in group}
    colours = plt.get_cmap("tab20")
    for k, agent in enumerate(np.unique(tracks.agent_id[chosen])):
        rows = chosen & (tracks.agent_id == agent)
        xy = to_plot(tracks.position[rows])
        group = group_of.get(int(agent))
        colour = colours((group if group is not None else k) % 20)
        ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, linewidth=2.2 if group is not None else 1.4)
        ax.plot(xy[-1, 0], xy[-1, 1], ">", color=colour, markersize=6)
        ax.annotate(str(agent) + (f" g{group}" if group is not None else ""), xy[0],
                    color=colour, fontsize=8, weight="bold")
    frame_word = "image pixels (col, row)" if on_image else f"world [m]{note}"
    ax.set_title(title or f"{recording.name}, frames {first_frame}..{last_frame}: tracks, "
                 f"obstacles (yellow), destinations (*), g = group; {frame_word}", fontsize=9)
    if not on_image:
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.3)
    elif len(recording.destinations):
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_case(windows: WindowBatch, scene_index: int, ids: list[int], focus_id: int,
              predicted: Prediction, simulated: Prediction, out_trajectories: str | Path,
              out_forces: str | Path) -> tuple[Path, Path]:
    """The paper's case study (sections 5.4–5.5) for one scene of a batch.

    Figure 1: observed, real future, predicted (SFMGNet, dashed) and SFMG-simulated (dotted)
    trajectories of ``ids``, with the scene's obstacles, in world metres. Figure 2: the four
    forces and the total acting on ``focus_id`` over the 12 predicted steps, predicted beside
    simulated, x and y components.

    Raises:
        ValueError: ``focus_id`` is not in the scene.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sfmgnet.contract import PREDICTED_FORCES

    s = scene_index
    slots = {int(a): k for k, a in enumerate(windows.agent_id[s]) if windows.agent_mask[s, k]}
    if focus_id not in slots:
        raise ValueError(f"focus_id: pedestrian {focus_id} is not in the chosen scene "
                         f"(it has {sorted(slots)})")
    shown = [i for i in ids if i in slots]
    out_trajectories, out_forces = Path(out_trajectories), Path(out_forces)
    out_trajectories.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(9, 7))
    for segment in windows.segments[s][windows.segment_mask[s]]:
        ax.plot(segment[:, 0], segment[:, 1], color="black", linewidth=2)
    colours = plt.get_cmap("tab10")
    for n, agent in enumerate(shown):
        k, colour = slots[agent], colours(n % 10)
        seen = windows.history_mask[s, k]
        past = windows.history[s, k][seen]
        ax.plot(past[:, 0], past[:, 1], "-", color="gray", linewidth=1.5)
        future = windows.future[s, k][windows.future_mask[s, k]]
        ax.plot(*np.vstack([past[-1:], future]).T, "-", color=colour, linewidth=2,
                label=f"{agent} real")
        ax.plot(*np.vstack([past[-1:], predicted.positions[s, k]]).T, "--", color=colour,
                linewidth=1.8)
        ax.plot(*np.vstack([past[-1:], simulated.positions[s, k]]).T, ":", color=colour,
                linewidth=2.2)
        ax.annotate(str(agent), past[-1], fontsize=9, weight="bold", color=colour)
    ax.set_title(f"{windows.recording[s]}, observed from frame {windows.start_frame[s]}: "
                 "grey observed, solid real, dashed SFMGNet, dotted SFMG", fontsize=9)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out_trajectories, dpi=110)
    plt.close(fig)

    k = slots[focus_id]
    t = np.arange(1, predicted.forces.shape[2] + 1) * windows.step_s
    fig, axes = plt.subplots(1, len(PREDICTED_FORCES), figsize=(16, 3.4), sharex=True)
    for c, (ax, name) in enumerate(zip(axes, PREDICTED_FORCES, strict=True)):
        for d, axis_name in enumerate("xy"):
            ax.plot(t, predicted.forces[s, k, :, c, d], "--", color=f"C{d}",
                    label=f"SFMGNet {axis_name}")
            ax.plot(t, simulated.forces[s, k, :, c, d], "-", color=f"C{d}",
                    label=f"SFMG {axis_name}")
        ax.set_title(f"{name} force on {focus_id}", fontsize=9)
        ax.set_xlabel("time after the last observation [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("[m/s²]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_forces, dpi=100)
    plt.close(fig)
    return out_trajectories, out_forces


def plot_force_profiles(models: dict[str, object], constants: dict[str, float],
                        out: str | Path) -> Path:
    """What real data changed in each force: the repulsion from a head-on walker and from a
    wall against distance, and the gaze force on a group leader against its lead, for each of
    ``models`` (name → network) beside the analytic SFMG force; the learned constants as text.

    Each value is the force's component along its physical direction (away from the other
    walker or the wall; backwards for the gaze) at the first step of a rollout of the
    canonical scenes of ``sfmgnet.evaluate.canonical``, so a model's curve is what its
    predictions feel.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sfmgnet.evaluate.canonical import CanonicalScene, canonical_forces

    distances = np.linspace(0.3, 3.0, 28)

    def pair(d: float) -> CanonicalScene:
        return CanonicalScene("", [[-d / 2, 0.0], [d / 2, 0.0]], [[1.2, 0.0], [-1.2, 0.0]],
                              [[10.0, 0.0], [-10.0, 0.0]], [-1, -1], [])

    def wall(d: float) -> CanonicalScene:
        return CanonicalScene("", [[0.0, 0.0]], [[1.2, 0.0]], [[10.0, 0.0]], [-1],
                              [[[-10.0, d], [10.0, d]]])

    def group(d: float) -> CanonicalScene:
        return CanonicalScene("", [[d, 0.0], [0.0, 0.0]], [[1.2, 0.0], [1.2, 0.0]],
                              [[10.0 + d, 0.0], [10.0, 0.0]], [0, 0], [])

    # (title, scene maker, force index, unit vector of the physical direction, x label)
    panels = [
        ("pedestrian force, head-on walker", pair, 2, (-1.0, 0.0), "distance [m]"),
        ("obstacle force, wall alongside", wall, 1, (0.0, -1.0), "distance to the wall [m]"),
        ("group gaze force on the leader", group, 3, (-1.0, 0.0), "lead over the follower [m]"),
    ]
    figure, axes = plt.subplots(1, len(panels) + 1, figsize=(16, 4))
    for ax, (title, make, index, direction, xlabel) in zip(axes, panels, strict=False):
        unit = np.asarray(direction)
        curves: dict[str, list[float]] = {name: [] for name in models}
        analytic_curve = []
        for d in distances:
            for name, net in models.items():
                network, analytic = canonical_forces(net, make(float(d)))  # type: ignore[arg-type]
                curves[name].append(float(network[0, index].numpy() @ unit))
            analytic_curve.append(float(analytic[0, index].numpy() @ unit))
        for (name, values), style in zip(curves.items(), ("-", "--", "-."), strict=False):
            ax.plot(distances, values, style, label=name)
        ax.plot(distances, analytic_curve, ":", color="grey", label="analytic SFMG")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("force along its direction [m/s²]")
        ax.set_yscale("symlog", linthresh=0.01)
        ax.legend(fontsize=8)
    axes[-1].axis("off")
    axes[-1].text(0.0, 0.95, "learned constants (real data)\n\n" + "\n".join(
        f"{name}: {value:.3g}" for name, value in constants.items()), va="top", family="monospace",
        fontsize=9, transform=axes[-1].transAxes)
    figure.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out
