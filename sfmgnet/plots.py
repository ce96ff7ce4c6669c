"""Figures: one simulation run of a synthetic crowd (walls, trajectories, groups, goals).

matplotlib (the ``plot`` extra) is imported here only, with the non-interactive Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sfmgnet.contract import NO_GROUP
from sfmgnet.sim.crowd import SPLIT_NAMES, SyntheticCrowd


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
