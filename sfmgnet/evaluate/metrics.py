"""Metrics of the protocol: ADE, FDE and the near-collision rate."""

from __future__ import annotations

import numpy as np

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
