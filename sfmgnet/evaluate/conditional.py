"""The conditional protocol of ``sfmgnet evaluate --condition nearest``: how much knowing one
neighbour's true future helps, the case a robot's plan creates.

For every target that comes within ``CONDITION_RADIUS_M`` of another person of its scene in
the true future (at the same step, that person annotated over the whole horizon), the nearest
such person (smallest distance over the horizon) is given their true future as a plan, and the
target's ADE and FDE are scored with it and without it (the plain prediction), over the same
windows. Each such target is one copy of its scene with one plan; the copies are rolled out in
chunks, trimmed to their real agents.

A predictor that cannot read a plan (cv, cv3) has a ratio of 1 by construction; so has a
network with every force off (``sfmgnet-kinematic``), which makes that column a check.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from sfmgnet.contract import NO_GROUP
from sfmgnet.evaluate.bootstrap import ratio_interval
from sfmgnet.evaluate.graph_predictor import network_inputs
from sfmgnet.evaluate.modes import InputsPredictor
from sfmgnet.evaluate.windows import WindowBatch

#: A target conditions on a person who comes at least this close to it in the truth [m].
CONDITION_RADIUS_M: Final = 1.0
#: Scene copies rolled out per call (each holds its whole scene).
COPIES_PER_CALL: Final = 256
#: Scene entries whose pairwise true distances are computed at once.
_ENTRIES_PER_PAIR_CHUNK: Final = 64
#: The agent-axis inputs of the rollout graph (trimmed to a chunk's real agents).
_AGENT_AXIS: Final = ("window", "agent_mask", "goal", "group_id", "plan", "plan_mask")


@dataclass(frozen=True)
class ConditionalPairs:
    """The conditioned targets of a batch of windows, in (entry, agent) order.

    Attributes:
        entry: (N,) scene entry of each target; target: (N,) its agent row; partner: (N,) the
            agent row of the person whose true future it is given.
    """

    entry: np.ndarray
    target: np.ndarray
    partner: np.ndarray

    def __len__(self) -> int:
        return len(self.entry)


def conditional_pairs(windows: WindowBatch, radius_m: float = CONDITION_RADIUS_M,
                      stride: int = 1) -> ConditionalPairs:
    """Every target with a partner within ``radius_m`` in the true future (see the module
    docstring); the nearest one, the lower row on a tie. With ``stride`` > 1, only the
    targets of every ``stride``-th scene entry (start frame: consecutive ones share most of
    their steps), for a dense scene's cost; the bootstrap's blocks stay start frames."""
    if stride < 1:
        raise ValueError(f"stride: at least 1, got {stride}")
    known = windows.future_mask.all(axis=-1) & windows.agent_mask  # (S, A) full futures
    n_agents = known.shape[1]
    not_self = ~np.eye(n_agents, dtype=bool)[None]
    closest = np.empty((len(known), n_agents, n_agents))
    for start in range(0, len(known), _ENTRIES_PER_PAIR_CHUNK):  # (s, A, A, 12, 2) stays small
        part = slice(start, start + _ENTRIES_PER_PAIR_CHUNK)
        future = windows.future[part]
        closest[part] = np.linalg.norm(future[:, :, None] - future[:, None], axis=-1).min(-1)
    candidate = windows.target_mask[:, :, None] & known[:, None] & not_self
    closest = np.where(candidate, closest, np.inf)
    partner = closest.argmin(axis=-1)
    near = closest.min(axis=-1) < radius_m
    near[np.arange(len(near)) % stride != 0] = False
    entry, target = np.nonzero(near)
    return ConditionalPairs(entry, target, partner[entry, target])


def _copies(inputs: dict[str, np.ndarray], windows: WindowBatch, pairs: ConditionalPairs,
            chunk: slice) -> dict[str, np.ndarray]:
    """Scene copies of ``pairs[chunk]``, each with its partner on its true future, trimmed to
    the chunk's largest number of real agents."""
    entry, partner = pairs.entry[chunk], pairs.partner[chunk]
    width = max(1, int(windows.agent_mask[entry].sum(axis=1).max()))
    copies = {name: value[entry][:, :width] if name in _AGENT_AXIS else
              (value if name == "module_mask" else value[entry])
              for name, value in inputs.items()}
    rows = np.arange(len(entry))
    copies["plan"] = copies["plan"].copy()
    copies["plan_mask"] = np.zeros_like(copies["plan_mask"])
    copies["plan"][rows, partner] = windows.future[entry, partner]
    copies["plan_mask"][rows, partner] = True
    return copies


def conditional_positions(predictor: InputsPredictor, windows: WindowBatch,
                          pairs: ConditionalPairs) -> np.ndarray:
    """(N, 12, 2) each conditioned target's prediction with its partner's true future [m]."""
    inputs = network_inputs(windows, predictor.goal_config, predictor.goal_source,
                            predictor.ablation, predictor.window_steps)
    out = np.zeros((len(pairs), windows.future.shape[2], 2))
    for start in range(0, len(pairs), COPIES_PER_CALL):
        chunk = slice(start, start + COPIES_PER_CALL)
        positions = predictor.run_inputs(_copies(inputs, windows, pairs, chunk)).positions
        out[chunk] = positions[np.arange(positions.shape[0]), pairs.target[chunk]]
    return out


def partner_in_group(windows: WindowBatch, pairs: ConditionalPairs) -> np.ndarray:
    """(N,) bool: the partner walks in the target's group (the formation force couples the
    two, so a group-mate's future tells more than a stranger's)."""
    group = windows.group_id[pairs.entry, pairs.target]
    return (group != NO_GROUP) & (group == windows.group_id[pairs.entry, pairs.partner])


@dataclass(frozen=True)
class ConditionalErrors:
    """Per conditioned target [m]: ADE and FDE without and with the partner's future, and the
    entry (start frame) of each, for block bootstraps."""

    entry: np.ndarray
    ade_without: np.ndarray
    ade_with: np.ndarray
    fde_without: np.ndarray
    fde_with: np.ndarray


def conditional_errors(windows: WindowBatch, pairs: ConditionalPairs, plain: np.ndarray,
                       conditioned: np.ndarray) -> ConditionalErrors:
    """The errors of ``plain`` (S, A, 12, 2) (the prediction without plans) and
    ``conditioned`` (N, 12, 2) on the conditioned targets."""
    truth = windows.future[pairs.entry, pairs.target]
    without = np.linalg.norm(plain[pairs.entry, pairs.target] - truth, axis=-1)
    with_plan = np.linalg.norm(conditioned - truth, axis=-1)
    return ConditionalErrors(pairs.entry, without.mean(axis=1), with_plan.mean(axis=1),
                             without[:, -1], with_plan[:, -1])


def conditional_summary(e: ConditionalErrors, chosen: np.ndarray | None, n_scenes: int
                        ) -> dict[str, Any]:
    """Mean ADE/FDE [m] without and with the partner's future over the targets ``chosen``
    ((N,) bool; None: all), and the with/without ratios with their 95 % block-bootstrap
    intervals over the ``n_scenes`` entries."""
    picked = np.ones(len(e.entry), bool) if chosen is None else chosen
    entry = e.entry[picked]
    return {"targets": int(picked.sum()),
            "ade_without": float(e.ade_without[picked].mean()),
            "ade_with": float(e.ade_with[picked].mean()),
            "fde_without": float(e.fde_without[picked].mean()),
            "fde_with": float(e.fde_with[picked].mean()),
            "ade_ratio": ratio_interval(entry, e.ade_with[picked], e.ade_without[picked],
                                        n_scenes).to_dict(),
            "fde_ratio": ratio_interval(entry, e.fde_with[picked], e.fde_without[picked],
                                        n_scenes).to_dict()}
