"""The one-person protocol of ``sfmgnet evaluate --alone``: what a robot that sees one person
gets, on every scene.

Each target is predicted alone (a scene of one, no neighbour, no group), its velocity
filter's noise statistic pooled over a session's causal history: the scene's earlier entries
(start frames) of the same recording replayed through :class:`~sfmgnet.noise_history.
NoiseHistory`, the very rule the service's sessions keep (the last ``NOISE_HISTORY_S``, one
entry per 0.4 s, never the entry itself). Scored beside it, on the same targets:

- ``crowd``: the plain protocol's prediction (everyone in the snapshot, no history): today's
  stateless answer;
- ``crowd_history``: everyone, the history pooled (a session's crowd answer);
- ``alone_own``: alone without history (a stateless request of one person: its own track);
- ``alone_history``: alone with the history (the protocol's answer).

The history holds what the windows hold: an entry exists where some target has its whole
20 steps, so a frame where nobody has is missing from it (a session would have seen it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from sfmgnet.contract import NO_GROUP, OBSERVED_STEPS
from sfmgnet.evaluate.bootstrap import ratio_interval
from sfmgnet.evaluate.graph_predictor import network_inputs
from sfmgnet.evaluate.metrics import displacement_errors
from sfmgnet.evaluate.modes import InputsPredictor
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.noise_history import NoiseHistory

#: One-person scenes rolled out per call.
SCENES_PER_CALL: Final = 4096
#: WindowBatch fields with an agent axis (the second).
_AGENT_FIELDS: Final = ("agent_id", "agent_mask", "history", "history_mask", "future",
                        "future_mask", "target_mask", "group_id")
#: WindowBatch fields with one value per entry.
_ENTRY_FIELDS: Final = ("recording", "start_frame", "segments", "segment_mask", "circles",
                        "circle_mask", "destinations", "destination_mask")


def entry_times_s(windows: WindowBatch) -> np.ndarray:
    """(S,) the time of each entry's "now" within its recording [s]: its start frame in steps
    of the recording's frame stride (the smallest gap between its start frames) times the
    annotation step, plus the observed 2.8 s."""
    times = np.zeros(windows.n_scenes)
    for name in np.unique(windows.recording):
        rows = np.flatnonzero(windows.recording == name)
        frames = windows.start_frame[rows]
        gaps = np.diff(np.unique(frames))
        stride = int(gaps.min()) if len(gaps) else 1
        times[rows] = ((frames - frames.min()) / stride + OBSERVED_STEPS - 1) * windows.step_s
    return times


def causal_noise_history(windows: WindowBatch, noise_sums: np.ndarray) -> np.ndarray:
    """(S, 2) the sums [m²] each entry pools: a session replayed over its recording's earlier
    entries, each adding its own ``noise_sums`` (S, 2) [m²] after it is answered."""
    times = entry_times_s(windows)
    pooled = np.zeros((windows.n_scenes, 2))
    for name in np.unique(windows.recording):
        rows = np.flatnonzero(windows.recording == name)
        history = NoiseHistory()
        for row in rows[np.argsort(times[rows], kind="stable")]:
            pooled[row] = history.pooled(times[row])
            history = history.with_scene(times[row], noise_sums[row])
    return pooled


def alone_windows(windows: WindowBatch) -> tuple[WindowBatch, np.ndarray]:
    """Every target of ``windows`` as a scene of its own (in (entry, agent) order, the
    harness's), without group; and (N,) the entry each came from."""
    entry, agent = np.nonzero(windows.target_mask)
    fields: dict[str, Any] = {name: getattr(windows, name)[entry, agent][:, None]
                              for name in _AGENT_FIELDS}
    fields["group_id"] = np.full_like(fields["group_id"], NO_GROUP)
    fields.update({name: getattr(windows, name)[entry] for name in _ENTRY_FIELDS})
    return WindowBatch(scene=windows.scene, step_s=windows.step_s, **fields), entry


def _positions(predictor: InputsPredictor, inputs: dict[str, np.ndarray],
               noise_history: np.ndarray) -> np.ndarray:
    """(S, A, 12, 2) the rollout of graph-format ``inputs`` with ``noise_history`` (S, 2),
    ``SCENES_PER_CALL`` scenes a call."""
    out = []
    for start in range(0, len(noise_history), SCENES_PER_CALL):
        part = slice(start, start + SCENES_PER_CALL)
        chunk = {name: value if name == "module_mask" else value[part]
                 for name, value in inputs.items()}
        chunk["noise_history"] = noise_history[part]
        out.append(predictor.run_inputs(chunk).positions)
    return np.concatenate(out)


@dataclass(frozen=True)
class AloneErrors:
    """Per target [m], in (entry, agent) order: ADE and FDE under each variant of the module
    docstring, and the entry of each (for block bootstraps)."""

    entry: np.ndarray
    ade: dict[str, np.ndarray]
    fde: dict[str, np.ndarray]


def alone_errors(predictor: InputsPredictor, windows: WindowBatch, crowd_positions: np.ndarray,
                 crowd_noise_sums: np.ndarray) -> AloneErrors:
    """The four variants' errors, from the plain protocol's prediction of ``windows``
    (``crowd_positions`` (S, A, 12, 2) [m], ``crowd_noise_sums`` (S, 2) [m²])."""
    history = causal_noise_history(windows, crowd_noise_sums)
    inputs = network_inputs(windows, predictor.goal_config, predictor.goal_source,
                            predictor.ablation, predictor.window_steps)
    alone, entry = alone_windows(windows)
    alone_inputs = network_inputs(alone, predictor.goal_config, predictor.goal_source,
                                  predictor.ablation, predictor.window_steps)
    predicted = {
        "crowd": crowd_positions,
        "crowd_history": _positions(predictor, inputs, history),
        "alone_own": _positions(predictor, alone_inputs, np.zeros((len(entry), 2))),
        "alone_history": _positions(predictor, alone_inputs, history[entry]),
    }
    ade, fde = {}, {}
    for name, positions in predicted.items():
        batch = windows if name.startswith("crowd") else alone
        ade[name], fde[name] = displacement_errors(positions, batch.future, batch.target_mask)
    return AloneErrors(entry, ade, fde)


def alone_summary(e: AloneErrors, n_entries: int) -> dict[str, Any]:
    """Mean ADE/FDE [m] of every variant, and alone-with-history over crowd (ADE, FDE) with
    their 95 % block-bootstrap intervals over the ``n_entries`` entries."""
    out: dict[str, Any] = {"targets": len(e.entry)}
    for name in e.ade:
        out[name] = {"ade": float(e.ade[name].mean()), "fde": float(e.fde[name].mean())}
    out["ade_ratio"] = ratio_interval(e.entry, e.ade["alone_history"], e.ade["crowd"],
                                      n_entries).to_dict()
    out["fde_ratio"] = ratio_interval(e.entry, e.fde["alone_history"], e.fde["crowd"],
                                      n_entries).to_dict()
    return out
