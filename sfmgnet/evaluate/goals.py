"""How well the goal direction e_α is estimated: the IMM against the last heading.

For every window, e_α at the last observed step is compared with the direction from there to
the true position 12 steps (4.8 s) later. Windows whose target moves less than
``MIN_DISPLACEMENT_M`` in those 4.8 s have no direction to speak of and are left out.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sfmgnet.config import GoalConfig
from sfmgnet.evaluate.windows import OBS_STEPS, PRED_STEPS, WINDOW_STEPS, WindowBatch
from sfmgnet.goals.tracker import GoalTracker

#: Targets that move less than this in the 4.8 s horizon are left out [m].
MIN_DISPLACEMENT_M = 0.5


def track_goal_directions(history: np.ndarray, history_mask: np.ndarray, step_s: float,
                          config: GoalConfig, destinations: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run one GoalTracker over many independent tracks' observed steps.

    Args:
        history: (N, T, 2) positions [m]; history_mask: (N, T) bool (False = not annotated).
        step_s: time between steps [s]; destinations: (D, 2) shared by all tracks, or None.

    Returns:
        (e_α (N, 2), goal mixture (N, 2), ready (N,)) after the last step.
    """
    tracker = GoalTracker(config, destinations)
    ids = np.arange(len(history))
    for step in range(history.shape[1]):
        seen = history_mask[:, step]
        tracker.update(ids[seen].tolist(), history[seen, step], step * step_s)
    estimate_ids = [i for i in ids.tolist() if i in tracker]
    direction = np.zeros((len(history), 2))
    goal = history[:, -1].copy()
    ready = np.zeros(len(history), bool)
    if estimate_ids:
        estimate = tracker.estimate(estimate_ids)
        direction[estimate_ids] = estimate.direction
        goal[estimate_ids] = estimate.goal_mixture
        ready[estimate_ids] = estimate.ready
    return direction, goal, ready


def window_goal_directions(windows: WindowBatch, config: GoalConfig,
                           use_destinations: bool) -> tuple[np.ndarray, np.ndarray]:
    """e_α and the goal mixture of every agent of every scene, (S, A, 2) each.

    Scenes of one recording share its destinations; each recording runs one tracker.
    """
    n_scenes, n_agents = windows.agent_mask.shape
    direction = np.zeros((n_scenes, n_agents, 2))
    goal = np.zeros((n_scenes, n_agents, 2))
    for name in np.unique(windows.recording):
        scenes = np.flatnonzero(windows.recording == name)
        mask = windows.agent_mask[scenes]
        destinations = None
        if use_destinations:
            first = scenes[0]
            destinations = windows.destinations[first][windows.destination_mask[first]]
        e, g, _ = track_goal_directions(windows.history[scenes][mask],
                                        windows.history_mask[scenes][mask], windows.step_s,
                                        config, destinations)
        block_e = np.zeros((len(scenes), n_agents, 2))
        block_g = np.zeros((len(scenes), n_agents, 2))
        block_e[mask], block_g[mask] = e, g
        direction[scenes], goal[scenes] = block_e, block_g
    return direction, goal


def angular_errors_deg(direction: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Angle between each estimated direction and the true one [deg]; an undefined (zero)
    estimate counts as 90° (it says nothing)."""
    norm_d = np.linalg.norm(direction, axis=-1)
    norm_t = np.linalg.norm(truth, axis=-1)
    cos = (direction * truth).sum(-1) / np.maximum(norm_d * norm_t, 1e-12)
    error = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return np.where(norm_d > 1e-9, error, 90.0)


def _summary(errors: np.ndarray) -> dict[str, Any]:
    return {"mean_deg": float(errors.mean()) if len(errors) else float("nan"),
            "median_deg": float(np.median(errors)) if len(errors) else float("nan"),
            "windows": len(errors)}


def goal_direction_errors(history: np.ndarray, history_mask: np.ndarray, future_end: np.ndarray,
                          step_s: float, config: GoalConfig,
                          destinations: dict[str, np.ndarray] | None = None,
                          group: np.ndarray | None = None) -> dict[str, Any]:
    """Errors of the IMM and of the last heading for target windows.

    Args:
        history: (N, 8, 2) observed target positions; history_mask: (N, 8).
        future_end: (N, 2) true position 12 steps after the last observed one [m].
        destinations: per recording name, its destinations; with ``group`` (N,) naming each
            window's recording, adds the ``imm+destinations`` entry.
    """
    truth = future_end - history[:, -1]
    keep = np.linalg.norm(truth, axis=-1) >= MIN_DISPLACEMENT_M
    history, history_mask, truth = history[keep], history_mask[keep], truth[keep]
    heading = history[:, -1] - history[:, -2]
    direction, _, _ = track_goal_directions(history, history_mask, step_s, config)
    results = {
        "imm": _summary(angular_errors_deg(direction, truth)),
        "heading": _summary(angular_errors_deg(heading, truth)),
    }
    if destinations is not None and group is not None:
        group = group[keep]
        with_destinations = np.zeros_like(direction)
        for name, points in destinations.items():
            rows = group == name
            if rows.any():
                with_destinations[rows], _, _ = track_goal_directions(
                    history[rows], history_mask[rows], step_s, config, points)
        results["imm+destinations"] = _summary(angular_errors_deg(with_destinations, truth))
    results["left_out_below_displacement_m"] = {"threshold_m": MIN_DISPLACEMENT_M,
                                                "windows": int((~keep).sum())}
    return results


def scene_goal_errors(windows: WindowBatch, config: GoalConfig) -> dict[str, Any]:
    """:func:`goal_direction_errors` on every target window of a scene."""
    target = windows.target_mask
    recordings = np.broadcast_to(windows.recording[:, None], target.shape)[target]
    destinations = {}
    for name in np.unique(windows.recording):
        first = np.flatnonzero(windows.recording == name)[0]
        destinations[str(name)] = windows.destinations[first][windows.destination_mask[first]]
    return goal_direction_errors(windows.history[target], windows.history_mask[target],
                                 windows.future[target][:, -1], windows.step_s, config,
                                 destinations, recordings)


def synthetic_windows(position: np.ndarray, active: np.ndarray, sim_step_s: float,
                      step_s: float, max_windows: int | None = None,
                      seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Protocol windows of a synthetic crowd resampled to the annotation step.

    Args:
        position: (R, T, A, 2) at ``sim_step_s``; active: (R, T, A).
        max_windows: keep at most this many, drawn at random with ``seed``.

    Returns:
        (history (N, 8, 2), future end (N, 2)).
    """
    stride = round(step_s / sim_step_s)
    pos, act = position[:, ::stride], active[:, ::stride]
    n_steps = pos.shape[1]
    starts = np.arange(n_steps - WINDOW_STEPS + 1)
    full = np.stack([act[:, s:s + WINDOW_STEPS].all(axis=1) for s in starts], axis=1)  # R,S,A
    run, start, agent = np.nonzero(full)
    if max_windows is not None and len(run) > max_windows:
        pick = np.sort(np.random.default_rng(seed).choice(len(run), max_windows, replace=False))
        run, start, agent = run[pick], start[pick], agent[pick]
    steps = start[:, None] + np.arange(OBS_STEPS)[None]
    history = pos[run[:, None], steps, agent[:, None]]
    future_end = pos[run, start + OBS_STEPS + PRED_STEPS - 1, agent]
    return history, future_end
