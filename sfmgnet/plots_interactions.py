"""``sfmgnet plot-interactions``: what each force of the real-data model contributes on real
scenes, against the distance and the time to the closest approach that the pedestrian force
reads; and the learned anticipation kernel itself.

Every output step of every predicted agent of the scenes' rollouts is one sample: the forces
at the start of that step (``Rollout.forces``), and, of the agent's closing neighbours at that
moment (from the rollout's own positions and velocities, through
``sfmgnet.physics.closest_approach``), the one that would come nearest: its d* and t*. Agents
with no closing neighbour count in neither curve.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from sfmgnet.contract import PREDICTED_FORCES
from sfmgnet.evaluate.graph_predictor import network_inputs
from sfmgnet.evaluate.network_predictor import SFMGNetPredictor
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.nn.calibrated import CalibratedSFMGNet
from sfmgnet.nn.interactions import LOOKAHEAD_S
from sfmgnet.nn.rollout import network_rollout
from sfmgnet.physics.closest_approach import closest_approach
from sfmgnet.physics.forces import Obstacles

#: Bin edges of the curves: d* [m] and t* [s].
DISTANCE_BINS_M = np.linspace(0.0, 2.0, 21)
TIME_BINS_S = np.linspace(0.0, LOOKAHEAD_S, 13)
#: Scene entries rolled out at once.
_ENTRIES_PER_CALL = 128


def interaction_samples(net: CalibratedSFMGNet, windows: WindowBatch, goal_source: str
                        ) -> dict[str, np.ndarray]:
    """Per (entry, agent, output step) with a closing neighbour: ``distance_m`` d*,
    ``time_s`` t* of the nearest such approach, and ``forces`` (N, 4) the magnitudes of the
    goal, obstacle, pedestrian and group forces at the start of the step [m/s²]."""
    predictor = SFMGNetPredictor(net, goal_source=goal_source)
    inputs = network_inputs(windows, predictor.goal_config, goal_source, "full",
                            net.window_steps)
    distance, time_s, forces = [], [], []
    for start in range(0, windows.n_scenes, _ENTRIES_PER_CALL):
        part = {k: torch.from_numpy(v if k == "module_mask" else
                                    v[start:start + _ENTRIES_PER_CALL])
                for k, v in inputs.items()}
        with torch.no_grad():
            result = network_rollout(net, part["window"], part["agent_mask"], part["goal"],
                                     part["group_id"], Obstacles.of_inputs(part),
                                     part["module_mask"])
        mask = part["agent_mask"]
        valid = mask[:, :, None] & mask[:, None] & ~torch.eye(mask.shape[1], dtype=torch.bool)
        for step in range(1, result.positions.shape[2]):  # the state the step starts from
            pos, vel = result.positions[:, :, step - 1], result.velocities[:, :, step - 1]
            approach = closest_approach(pos[:, :, None] - pos[:, None],
                                        vel[:, :, None] - vel[:, None], LOOKAHEAD_S)
            closing = valid & (approach.closing > 0)
            nearest = torch.where(closing, approach.distance_m, torch.inf).min(dim=2)
            has = torch.isfinite(nearest.values) & mask
            when = torch.gather(approach.time_s, 2, nearest.indices[..., None])[..., 0]
            distance.append(nearest.values[has].numpy())
            time_s.append(when[has].numpy())
            size = torch.linalg.vector_norm(result.forces[:, :, step, :4], dim=-1)
            forces.append(size[has].numpy())
    return {"distance_m": np.concatenate(distance), "time_s": np.concatenate(time_s),
            "forces": np.concatenate(forces)}


def binned_means(x: np.ndarray, values: np.ndarray, edges: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bin centres, mean of each column of ``values`` per bin (NaN if empty), counts)."""
    index = np.digitize(x, edges) - 1
    inside = (index >= 0) & (index < len(edges) - 1)
    counts = np.bincount(index[inside], minlength=len(edges) - 1)
    sums = np.stack([np.bincount(index[inside], values[inside, k], minlength=len(edges) - 1)
                     for k in range(values.shape[1])], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = sums / counts[:, None]
    return (edges[:-1] + edges[1:]) / 2, means, counts


def plot_interactions(net: CalibratedSFMGNet, scenes: Mapping[str, WindowBatch],
                      goal_source: str, out: str | Path) -> Path:
    """The figure (see the module docstring): mean force magnitudes against d* and against
    t* on ``scenes``, the learned kernel over (d*, t*), and the learned constants."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = [interaction_samples(net, windows, goal_source) for windows in scenes.values()]
    joined = {k: np.concatenate([s[k] for s in samples]) for k in samples[0]}
    figure, axes = plt.subplots(1, 4, figsize=(19, 4.2))
    for ax, key, edges, label in ((axes[0], "distance_m", DISTANCE_BINS_M,
                                   "d*: distance at the closest approach [m]"),
                                  (axes[1], "time_s", TIME_BINS_S,
                                   "t*: time until it [s]")):
        centres, means, counts = binned_means(joined[key], joined["forces"], edges)
        for k, name in enumerate(PREDICTED_FORCES[:4]):
            ax.plot(centres, means[:, k], marker="o", markersize=3, label=name)
        ax.set_xlabel(label)
        ax.set_ylabel("mean |force| [m/s²]")
        ax.set_yscale("log")
        ax.set_title(f"{', '.join(scenes)}: {int(counts.sum())} agent-steps", fontsize=10)
        ax.legend(fontsize=8)
    d, t = np.meshgrid(DISTANCE_BINS_M, np.linspace(0.0, LOOKAHEAD_S, 49))
    with torch.no_grad():
        kernel = net.pedestrian.magnitude(torch.from_numpy(d).to(net.strength.dtype),
                                          torch.from_numpy(t).to(net.strength.dtype)).numpy()
    image = axes[2].pcolormesh(d, t, kernel, shading="auto", cmap="viridis")
    axes[2].contour(d, t, kernel, levels=[0.01, 0.03, 0.1, 0.3, 1.0], colors="white",
                    linewidths=0.7)
    figure.colorbar(image, ax=axes[2], label="[m/s²]")
    axes[2].set_xlabel("d* [m]")
    axes[2].set_ylabel("t* [s]")
    axes[2].set_title("net3's kernel Σ a_j exp(−d*/b_j − t*/T_j)\n(times closing and "
                      "anisotropy)", fontsize=10)
    axes[3].axis("off")
    axes[3].text(0.0, 0.98, "learned constants\n\n" + "\n".join(
        f"{name}: {value:.3g}" for name, value in net.constants().items()), va="top",
        family="monospace", fontsize=8, transform=axes[3].transAxes)
    figure.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=100)
    plt.close(figure)
    return out
