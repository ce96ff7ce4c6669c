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

    Only the pairs whose valid positions' bounding boxes come within the threshold of each
    other can be closer than it at some step; they alone are measured, step by step (a
    75-agent scene has 2,775 pairs, of which a few dozen are candidates).

    Args:
        positions: (S, A, T, 2) [m]; valid: (S, A, T) bool.

    Returns:
        (S, T) bool.
    """
    n_scenes, n_agents, n_steps = positions.shape[:3]
    hits = np.zeros((n_scenes, n_steps), bool)
    low, high = valid_bounding_boxes(positions, valid)  # (S, A, 2) each
    first, second = np.triu_indices(n_agents, k=1)
    for start in range(0, n_scenes, SCENES_PER_CHUNK):
        chunk = slice(start, start + SCENES_PER_CHUNK)
        near = boxes_within(low[chunk, first], high[chunk, first], low[chunk, second],
                            high[chunk, second], NEAR_COLLISION_M)  # (S', pairs)
        scene, pair = np.nonzero(near)
        scene += start
        a, b = first[pair], second[pair]
        gap = positions[scene, a] - positions[scene, b]  # (P, T, 2)
        close = (valid[scene, a] & valid[scene, b]
                 & (gap[..., 0] ** 2 + gap[..., 1] ** 2 < NEAR_COLLISION_M**2))
        np.logical_or.at(hits, scene, close)
    return hits


#: Scenes whose agent pairs are boxed at once in :func:`near_collisions` ((S', A², 2) arrays).
SCENES_PER_CHUNK = 256


#: Margin on the bounding-box tests that prune pairs, far above their rounding and far below
#: any threshold [m]: a pruned pair cannot collide.
_BOX_SLACK_M = 1e-6


def valid_bounding_boxes(positions: np.ndarray, valid: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(…, 2) lower and upper corners of each path's valid positions; a path with none gets an
    empty box (+inf, −inf) that overlaps nothing.

    Args:
        positions: (…, T, 2) [m]; valid: (…, T) bool.
    """
    low = np.full((*positions.shape[:-2], 2), np.inf)
    high = np.full_like(low, -np.inf)
    # Step by step: numpy reduces a middle axis of length 12 ahead of one of length 2 slowly.
    for step in range(positions.shape[-2]):
        known = valid[..., step, None]
        np.minimum(low, np.where(known, positions[..., step, :], np.inf), out=low)
        np.maximum(high, np.where(known, positions[..., step, :], -np.inf), out=high)
    return low, high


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
#: Targets whose candidate pairs are found at once (their (N, A, 2) box arrays).
TARGETS_PER_CHUNK = 4096


def boxes_within(primary_low: np.ndarray, primary_high: np.ndarray, low: np.ndarray,
                 high: np.ndarray, distance_m: float) -> np.ndarray:
    """(N, K) whether each primary box comes within ``distance_m`` of its box along both axes:
    two points of these boxes can be no closer otherwise.

    Args:
        primary_low, primary_high: (N, K, 2) corners [m], or (N, 1, 2) for one primary box
            against K; low, high: (N, K, 2) [m].
    """
    reach = distance_m + _BOX_SLACK_M
    apart = (low > primary_high + reach) | (primary_low > high + reach)
    return ~(apart[..., 0] | apart[..., 1])


def trajnet_pair_collisions(primary: np.ndarray, other: np.ndarray, other_known: np.ndarray
                            ) -> np.ndarray:
    """Whether each primary path collides with its other, Trajnet++'s way.

    Between consecutive steps where the other is known (its common frames with the primary's
    prediction, gaps skipped over as Trajnet++ does), both paths are sampled at
    ``TRAJNET_INTERPOLATION_PARTS + 1`` equally spaced points, paired in order; a distance of
    at most 2 × ``TRAJNET_PERSON_RADIUS_M`` is a collision. Every sampled point lies in its
    path's bounding box, so callers test only the pairs :func:`boxes_within` keeps.

    Args:
        primary, other: (P, T, 2) paths [m]; other_known: (P, T) bool (False: the other is not
            there at that step).

    Returns:
        (P,) bool.
    """
    n_steps = primary.shape[1]
    # Index of the next known step after each step (n_steps: none).
    following = np.full(other_known.shape, n_steps)
    after = np.full(other_known.shape[:1], n_steps)
    for step in range(n_steps - 1, -1, -1):
        following[:, step] = after
        after = np.where(other_known[:, step], step, after)
    # Every segment at once: (P, T − 1), each step paired with the next known one, in the
    # primary's position relative to the other's: r(f) = r₀ + f (r₁ − r₀) on a segment.
    nxt = following[:, :-1]
    segment = other_known[:, :-1] & (nxt < n_steps)
    safe = np.minimum(nxt, n_steps - 1)
    relative = primary - other  # (P, T, 2)
    r0 = relative[:, :-1]
    change = np.take_along_axis(relative, safe[..., None], axis=1) - r0
    gap = np.full(segment.shape, np.inf)
    for f in np.linspace(0.0, 1.0, TRAJNET_INTERPOLATION_PARTS + 1):
        point = r0 + f * change
        np.minimum(gap, np.sqrt(point[..., 0] ** 2 + point[..., 1] ** 2), out=gap)
    return (segment & (gap <= 2 * TRAJNET_PERSON_RADIUS_M)).any(axis=1)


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
    all_steps = np.broadcast_to(agent_mask[..., None], positions.shape[:3])
    predicted_box = valid_bounding_boxes(positions, all_steps)  # (S, A, 2) twice
    true_box = valid_bounding_boxes(future, future_mask)
    primary_box = predicted_box[0][scenes, rows], predicted_box[1][scenes, rows]  # (N, 2)
    hit1, hit2 = np.zeros(len(scenes), bool), np.zeros(len(scenes), bool)
    has_other = np.zeros(len(scenes), bool)
    reach = 2 * TRAJNET_PERSON_RADIUS_M
    for start in range(0, len(scenes), TARGETS_PER_CHUNK):
        chunk = slice(start, start + TARGETS_PER_CHUNK)
        s, r = scenes[chunk], rows[chunk]
        not_self = np.arange(n_agents)[None] != r[:, None]  # (N, A)
        predicted = agent_mask[s] & not_self
        has_other[chunk] = predicted.any(axis=1)
        low, high = primary_box[0][chunk, None], primary_box[1][chunk, None]  # (N, 1, 2)
        for hit, (other_low, other_high), paths, known, allowed in (
                (hit1, predicted_box, positions, all_steps, predicted),
                (hit2, true_box, future, future_mask, not_self)):
            pair, agent = np.nonzero(boxes_within(low, high, other_low[s], other_high[s], reach)
                                     & allowed)
            target = s[pair]
            collided = trajnet_pair_collisions(positions[target, r[pair]], paths[target, agent],
                                               known[target, agent])
            hit[start + pair[collided]] = True
    return {"col1": float(100 * hit1[has_other].mean()) if has_other.any() else float("nan"),
            "col2": float(100 * hit2.mean()), "targets": len(scenes)}
