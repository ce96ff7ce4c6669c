"""Goal directions e_α for the agents of evaluation windows, and how well they are estimated.

The IMM sees each agent's observed positions and, as known inputs, the social accelerations
(obstacles, neighbours, group) that the SFMG physics computes from the observed scene, so its
modes compete on the goal alone. Those forces are computed without knowing any goal: the
desired direction is the observed heading and the desired speed the observed speed.

Quality: for every window, e_α at the last observed step against the direction from there to
the true position 12 steps (4.8 s) later. Windows whose target moves less than
``MIN_DISPLACEMENT_M`` in those 4.8 s have no direction to speak of and are left out.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.contract import GOAL_SOURCES, HEADING_SPAN_S, NO_GROUP
from sfmgnet.data.base import Recording, Tracks
from sfmgnet.evaluate.windows import OBSERVED_STEPS, WindowBatch, build_windows, concatenate
from sfmgnet.goals.tracker import GoalTracker
from sfmgnet.tracks import grid_heading_directions

#: Targets that move less than this in the 4.8 s horizon are left out [m].
MIN_DISPLACEMENT_M = 0.5


def observed_social_accelerations(windows: WindowBatch, params: SFMGParams | None = None
                                  ) -> np.ndarray:
    """:func:`social_accelerations` at every observed step of every window, (S, A, 8, 2).

    Step 0 (no velocity) is zero. The forces are the physics' own, in torch, imported here: the
    goal sources without observed forces (``heading``, ``heading3``) leave torch unloaded.
    """
    import torch

    from sfmgnet.physics.forces import Obstacles, social_accelerations

    params = params or SFMGParams()
    dtype = torch.float64
    obstacles = Obstacles(
        torch.as_tensor(windows.segments, dtype=dtype), torch.as_tensor(windows.segment_mask),
        torch.as_tensor(windows.circles, dtype=dtype), torch.as_tensor(windows.circle_mask),
    )
    group_id = torch.as_tensor(windows.group_id)
    history = torch.as_tensor(windows.history, dtype=dtype)
    seen = torch.as_tensor(windows.history_mask)
    social = torch.zeros_like(history)
    for step in range(1, OBSERVED_STEPS):
        mask = seen[:, :, step] & seen[:, :, step - 1]
        social[:, :, step] = social_accelerations(history[:, :, step], history[:, :, step - 1],
                                                  mask, group_id, obstacles, windows.step_s,
                                                  params)
    return social.numpy()


def run_goal_tracker(history: np.ndarray, history_mask: np.ndarray, step_s: float,
                     config: GoalConfig, destinations: np.ndarray | None = None,
                     accelerations: np.ndarray | None = None) -> GoalTracker:
    """One GoalTracker run over many independent tracks' observed steps (track i has id i).

    Args:
        history: (N, T, 2) positions [m]; history_mask: (N, T) bool (False = not annotated).
        step_s: time between steps [s]; destinations: (D, 2) shared by all tracks, or None.
        accelerations: (N, T, 2) social accelerations at each step [m/s²]; the one of step k
            acts until step k + 1. None: none known.
    """
    tracker = GoalTracker(config, destinations)
    ids = np.arange(len(history))
    last_force = np.zeros((len(history), 2))
    for step in range(history.shape[1]):
        seen = history_mask[:, step]
        tracker.update(ids[seen].tolist(), history[seen, step], step * step_s,
                       None if accelerations is None else last_force[seen])
        if accelerations is not None:
            last_force = np.where(seen[:, None], accelerations[:, step], last_force)
    return tracker


def track_goal_directions(history: np.ndarray, history_mask: np.ndarray, step_s: float,
                          config: GoalConfig, destinations: np.ndarray | None = None,
                          accelerations: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`run_goal_tracker`'s estimate after the last step: (e_α (N, 2), goal mixture
    (N, 2), ready (N,)); a track the tracker never started has e_α = 0 and its last
    position as goal."""
    tracker = run_goal_tracker(history, history_mask, step_s, config, destinations,
                               accelerations)
    estimate_ids = [i for i in range(len(history)) if i in tracker]
    direction = np.zeros((len(history), 2))
    goal = history[:, -1].copy()
    ready = np.zeros(len(history), bool)
    if estimate_ids:
        estimate = tracker.estimate(estimate_ids)
        direction[estimate_ids] = estimate.direction
        goal[estimate_ids] = estimate.goal_mixture
        ready[estimate_ids] = estimate.ready
    return direction, goal, ready


def recording_agents(windows: WindowBatch, use_destinations: bool
                     ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """Per recording of ``windows`` (one tracker each): its scenes' indices, their agent
    mask and the recording's destinations (None unless ``use_destinations``)."""
    for name in np.unique(windows.recording):
        scenes = np.flatnonzero(windows.recording == name)
        destinations = None
        if use_destinations:
            first = scenes[0]
            destinations = windows.destinations[first][windows.destination_mask[first]]
        yield scenes, windows.agent_mask[scenes], destinations


@dataclass(frozen=True)
class WindowHypotheses:
    """Every agent's goal hypotheses at the last observed step of its window.

    Attributes:
        position: (S, A, 2) the IMM's position estimate [m].
        hypotheses: (S, A, H, 2) [m]; probabilities: (S, A, H) μ (0 for padding: recordings
            differ in their destinations; an agent the tracker could not start has μ = 1 on
            one hypothesis straight ahead).
    """

    position: np.ndarray
    hypotheses: np.ndarray
    probabilities: np.ndarray


def window_goal_hypotheses(windows: WindowBatch, config: GoalConfig, use_destinations: bool,
                           social: np.ndarray | None) -> WindowHypotheses:
    """The IMM's hypotheses of every agent of every scene (as :func:`window_goal_directions`
    runs it: one tracker per recording)."""
    n_scenes, n_agents = windows.agent_mask.shape
    runs = []
    for scenes, mask, destinations in recording_agents(windows, use_destinations):
        history = windows.history[scenes][mask]
        tracker = run_goal_tracker(history, windows.history_mask[scenes][mask],
                                   windows.step_s, config, destinations,
                                   None if social is None else social[scenes][mask])
        runs.append((scenes, mask, history, tracker))
    n_hyp = max([config.n_hypotheses] + [t.n_modes for *_, t in runs])
    position = windows.history[:, :, OBSERVED_STEPS - 1].copy()
    hypotheses = np.repeat(position[:, :, None, :], n_hyp, axis=2)
    probabilities = np.zeros((n_scenes, n_agents, n_hyp))
    probabilities[:, :, 0] = 1.0
    for scenes, mask, history, tracker in runs:
        rows = [i for i in range(len(history)) if i in tracker]
        block_x = np.repeat(history[:, -1][:, None], n_hyp, axis=1)
        block_p = np.zeros((len(history), n_hyp))
        block_p[:, 0] = 1.0
        block_pos = history[:, -1].copy()
        if rows:
            estimate = tracker.estimate(rows)
            ready = estimate.ready
            h = estimate.hypotheses.shape[1]
            ready_rows = np.asarray(rows)[ready]
            block_x[ready_rows, :h] = estimate.hypotheses[ready]
            block_p[ready_rows] = 0.0
            block_p[ready_rows, :h] = estimate.mode_probabilities[ready]
            block_pos[ready_rows] = estimate.position[ready]
        for target, block in ((hypotheses, block_x), (probabilities, block_p),
                              (position, block_pos)):
            full = target[scenes]
            full[mask] = block
            target[scenes] = full
    return WindowHypotheses(position, hypotheses, probabilities)


def window_goal_directions(windows: WindowBatch, config: GoalConfig, use_destinations: bool,
                           social: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """e_α and the goal mixture of every agent of every scene, (S, A, 2) each.

    Scenes of one recording share its destinations; each recording runs one tracker.

    Args:
        social: (S, A, 8, 2) from :func:`observed_social_accelerations`, or None to run the
            IMM without known forces.
    """
    n_scenes, n_agents = windows.agent_mask.shape
    direction = np.zeros((n_scenes, n_agents, 2))
    goal = np.zeros((n_scenes, n_agents, 2))
    for scenes, mask, destinations in recording_agents(windows, use_destinations):
        e, g, _ = track_goal_directions(
            windows.history[scenes][mask], windows.history_mask[scenes][mask], windows.step_s,
            config, destinations, None if social is None else social[scenes][mask])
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


def scene_goal_errors(windows: WindowBatch, config: GoalConfig) -> dict[str, Any]:
    """Errors of the IMM (with social forces; without; with destinations) and of the last
    heading over every target window of a scene."""
    target = windows.target_mask
    truth = windows.future[target][:, -1] - windows.history[target][:, -1]
    keep = np.linalg.norm(truth, axis=-1) >= MIN_DISPLACEMENT_M
    truth = truth[keep]

    def errors(direction: np.ndarray) -> dict[str, Any]:
        return _summary(angular_errors_deg(direction[target][keep], truth))

    heading = grid_heading_directions(windows.history, windows.history_mask, windows.step_s,
                                      HEADING_SPAN_S["heading"])
    social = observed_social_accelerations(windows)
    results = {
        "imm": errors(window_goal_directions(windows, config, False, social)[0]),
        "heading": errors(heading),
        "imm+destinations": errors(window_goal_directions(windows, config, True, social)[0]),
        "imm-without-social-forces": errors(window_goal_directions(windows, config, False,
                                                                   None)[0]),
        "left_out_below_displacement_m": {"threshold_m": MIN_DISPLACEMENT_M,
                                          "windows": int((~keep).sum())},
    }
    return results


def synthetic_recordings(position: np.ndarray, active: np.ndarray, group_id: np.ndarray,
                         segments: np.ndarray, sim_step_s: float, step_s: float,
                         names: list[str]) -> list[Recording]:
    """Synthetic runs as annotated recordings at ``step_s`` (every ``step_s / sim_step_s``-th
    simulator step), so they go through the same windows as real scenes.

    Args:
        position: (R, T, A, 2); active: (R, T, A); group_id: (R, A); segments: (R, M, 2, 2).
    """
    stride = round(step_s / sim_step_s)
    recordings = []
    for run, name in enumerate(names):
        pos, act = position[run, ::stride], active[run, ::stride]
        step, agent = np.nonzero(act)
        groups = tuple(tuple(np.flatnonzero(group_id[run] == g).tolist())
                       for g in np.unique(group_id[run]) if g != NO_GROUP)
        tracks = Tracks(step.astype(np.int64), agent.astype(np.int64), pos[step, agent].astype(
            np.float64), 1, step_s)
        recordings.append(Recording(name, tracks, groups=groups,
                                    segments=segments[run].astype(np.float64)))
    return recordings


def synthetic_windows(crowd_arrays: dict[str, np.ndarray], runs: np.ndarray, sim_step_s: float,
                      step_s: float) -> WindowBatch:
    """The protocol windows of the synthetic runs ``runs``, as one batch."""
    recordings = synthetic_recordings(
        crowd_arrays["position"][runs], crowd_arrays["active"][runs],
        crowd_arrays["group_id"][runs], crowd_arrays["segments"][runs], sim_step_s, step_s,
        [f"run{r}" for r in runs])
    batches = [build_windows(r, "synthetic") for r in recordings]
    return concatenate([b for b in batches if b.n_scenes], "synthetic")


def goal_points(windows: WindowBatch, config: GoalConfig, source: str,
                distance_m: float) -> np.ndarray:
    """The goal point handed to a rollout, (S, A, 2) [m]: ``distance_m`` ahead of each agent's
    last observed position along its goal direction (``contract.GOAL_SOURCES``). ``"imm"``
    runs the IMM with the scene's destinations and the observed social forces and falls back
    to the last heading where the IMM could not start the track.
    """
    if source not in GOAL_SOURCES:
        raise ValueError(f"goal source {source!r}; known: {', '.join(GOAL_SOURCES)}")
    now = windows.history[:, :, OBSERVED_STEPS - 1]
    # The heading the service computes from a session's tracks, on the annotation grid.
    heading = grid_heading_directions(windows.history, windows.history_mask, windows.step_s,
                                      HEADING_SPAN_S[source])
    if source == "imm":
        direction, _ = window_goal_directions(windows, config, use_destinations=True,
                                              social=observed_social_accelerations(windows))
        known = np.linalg.norm(direction, axis=-1, keepdims=True) > 0
        heading = np.where(known, direction, heading)
    return now + distance_m * heading
