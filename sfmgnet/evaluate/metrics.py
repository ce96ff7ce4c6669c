"""Metrics of the protocol: ADE, FDE and the near-collision rate."""

from __future__ import annotations

from typing import Final

import numpy as np

#: Bands of a target's observed mean speed [m/s], low end inclusive: the standing (who chose
#: where they stand, and whom no force should push), the slow, walkers and the fast.
SPEED_BANDS: Final = (("standing", 0.0, 0.1), ("slow", 0.1, 0.6), ("walking", 0.6, 1.0),
                      ("fast", 1.0, float("inf")))

#: Two pedestrians closer than this are a near-collision (Sun et al. 2020's criterion, as in
#: the paper) [m].
NEAR_COLLISION_M = 0.1


def displacement_errors(predicted: np.ndarray, future: np.ndarray,
                        target_mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-target average and final displacement errors [m].

    Args:
        predicted, future: (S, A, T, 2) [m]; target_mask: (S, A) bool.

    Returns:
        (ade, fde), each (number of targets,) in (scene, agent) order.
    """
    error = np.linalg.norm(predicted - future, axis=-1)[target_mask]  # (N, T)
    return error.mean(axis=1), error[:, -1]


def observed_mean_speed(history: np.ndarray, history_mask: np.ndarray, step_s: float
                        ) -> np.ndarray:
    """(S, A) mean speed over each agent's observed displacements between consecutive
    annotated steps [m/s] (0 with fewer than two).

    Args:
        history: (S, A, T, 2) [m]; history_mask: (S, A, T) bool; step_s: annotation step [s].
    """
    both = history_mask[:, :, 1:] & history_mask[:, :, :-1]
    step = np.linalg.norm(history[:, :, 1:] - history[:, :, :-1], axis=-1)
    count = both.sum(axis=-1)
    return np.where(both, step, 0.0).sum(axis=-1) / np.maximum(count, 1) / step_s
def mode_displacement_errors(futures: np.ndarray, truth: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Each future's average and final displacement error [m] (minADE_M / minFDE_M are their
    minima over the M futures).

    Args:
        futures: (N, M, T, 2) [m], M futures of each of N targets; truth: (N, T, 2) [m].

    Returns:
        (ade, fde), each (N, M).
    """
    distance = np.linalg.norm(futures - truth[:, None], axis=-1)  # (N, M, T)
    return distance.mean(axis=2), distance[:, :, -1]


def near_collisions(positions: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Whether any two valid pedestrians of a scene are closer than ``NEAR_COLLISION_M``.

    Args:
        positions: (S, A, T, 2) [m]; valid: (S, A, T) bool.

    Returns:
        (S, T) bool.
    """
    n_agents, n_steps = positions.shape[1], positions.shape[2]
    not_self = ~np.eye(n_agents, dtype=bool)[None]
    hits = np.zeros((positions.shape[0], n_steps), bool)
    # One step at a time keeps the pair array at (S, A, A) instead of (S, A, A, T, 2).
    for step in range(n_steps):
        # Centre each scene first so |a − b|² = |a|² + |b|² − 2 a·b loses no precision at the
        # 1 cm² scale of the threshold (coordinates are tens of metres).
        p = positions[:, :, step] - positions[:, :1, step]
        norm_sq = (p**2).sum(-1)
        gap_sq = norm_sq[:, :, None] + norm_sq[:, None, :] - 2 * np.einsum("sad,sbd->sab", p, p)
        pair = valid[:, :, None, step] & valid[:, None, :, step] & not_self
        hits[:, step] = (pair & (gap_sq < NEAR_COLLISION_M**2)).any(axis=(1, 2))
    return hits


def near_collision_rate(positions: np.ndarray, valid: np.ndarray,
                        target_mask: np.ndarray) -> float:
    """Share of future steps, over all windows, at which two pedestrians of the window's scene
    are closer than 0.1 m.

    Every window (target) of a scene counts that scene's steps once, so scenes weigh by their
    number of targets, as the ADE does.
    """
    weights = target_mask.sum(axis=1)
    if weights.sum() == 0:
        return 0.0
    hits = near_collisions(positions, valid).mean(axis=1)
    return float((hits * weights).sum() / weights.sum())


#: Trajnet++'s collision test (trajnetplusplustools.metrics.collision): two people collide
#: when, on a segment between consecutive common frames sampled at its ends and middle, they
#: come within twice this radius [m].
TRAJNET_PERSON_RADIUS_M = 0.1
#: Parts each segment is cut into for that test (2: its two ends and its middle).
TRAJNET_INTERPOLATION_PARTS = 2
#: Targets whose collisions are tested at once (their (N, A, T, 2) segment arrays: about 10 MB
#: each at 75 agents).
TARGETS_PER_CHUNK = 512


def trajnet_collisions(primary: np.ndarray, others: np.ndarray, others_known: np.ndarray
                       ) -> np.ndarray:
    """Whether each primary path collides with any of its others, Trajnet++'s way.

    Between consecutive steps where the other is known (its common frames with the primary's
    prediction, gaps skipped over as Trajnet++ does), both paths are sampled at
    ``TRAJNET_INTERPOLATION_PARTS + 1`` equally spaced points, paired in order; a distance of
    at most 2 × ``TRAJNET_PERSON_RADIUS_M`` is a collision.

    Args:
        primary: (N, T, 2) predicted paths [m]; others: (N, K, T, 2) [m]; others_known: (N, K,
            T) bool (False: that other is not there at that step, or is no one).

    Returns:
        (N,) bool.
    """
    n_steps = primary.shape[1]
    # Others no target of this chunk ever sees (padding rows, people gone) add nothing.
    seen = others_known.any(axis=(0, 2))
    if not seen.all():
        others, others_known = others[:, seen], others_known[:, seen]
    # Index of the next known step after each step (n_steps: none).
    following = np.full(others_known.shape, n_steps)
    after = np.full(others_known.shape[:2], n_steps)
    for step in range(n_steps - 1, -1, -1):
        following[:, :, step] = after
        after = np.where(others_known[:, :, step], step, after)
    # Every segment at once: (N, K, T − 1), each step paired with the next known one, in the
    # primary's position relative to the other's: r(f) = r₀ + f (r₁ − r₀) on a segment.
    nxt = following[:, :, :-1]
    segment = others_known[:, :, :-1] & (nxt < n_steps)
    safe = np.minimum(nxt, n_steps - 1)
    relative = primary[:, None] - others  # (N, K, T, 2)
    r0 = relative[:, :, :-1]
    # Without gaps each segment ends at the next step: a slice instead of a gather.
    consecutive = (safe[segment] == np.nonzero(segment)[2] + 1).all()
    following_relative = (relative[:, :, 1:] if consecutive
                          else np.take_along_axis(relative, safe[..., None], axis=2))
    change = following_relative - r0
    gap = np.full(segment.shape, np.inf)
    for f in np.linspace(0.0, 1.0, TRAJNET_INTERPOLATION_PARTS + 1):
        np.minimum(gap, np.linalg.norm(r0 + f * change, axis=-1), out=gap)
    return (segment & (gap <= 2 * TRAJNET_PERSON_RADIUS_M)).any(axis=(1, 2))


def trajnet_collision_rates(positions: np.ndarray, future: np.ndarray, future_mask: np.ndarray,
                            agent_mask: np.ndarray, target_mask: np.ndarray
                            ) -> dict[str, float]:
    """Trajnet++'s Col-I and Col-II [% of targets], each target as a scene's primary.

    Col-I: the target's prediction collides with another agent's prediction, over the
    targets with another agent; Col-II: it collides with another agent's true future, over
    all targets (Trajnet++'s evaluator: ``trajnet_evaluator.py``).

    Args:
        positions: (S, A, T, 2) predictions [m]; future: (S, A, T, 2) truth [m];
            future_mask: (S, A, T); agent_mask: (S, A) predicted agents; target_mask: (S, A).
    """
    scenes, rows = np.nonzero(target_mask)
    if not len(scenes):
        return {"col1": float("nan"), "col2": float("nan"), "targets": 0}
    n_agents = agent_mask.shape[1]
    col1, col2, has_other = [], [], []
    for start in range(0, len(scenes), TARGETS_PER_CHUNK):  # (N, A, T, 2) copies stay small
        s, r = scenes[start:start + TARGETS_PER_CHUNK], rows[start:start + TARGETS_PER_CHUNK]
        not_self = np.arange(n_agents)[None] != r[:, None]  # (N, A)
        predicted = agent_mask[s] & not_self
        primary = positions[s, r]
        col1.append(trajnet_collisions(primary, positions[s], np.broadcast_to(
            predicted[..., None], (*predicted.shape, primary.shape[1]))))
        col2.append(trajnet_collisions(primary, future[s], future_mask[s] & not_self[..., None]))
        has_other.append(predicted.any(axis=1))
    hit1, hit2, other = np.concatenate(col1), np.concatenate(col2), np.concatenate(has_other)
    return {"col1": float(100 * hit1[other].mean()) if other.any() else float("nan"),
            "col2": float(100 * hit2.mean()), "targets": len(scenes)}
