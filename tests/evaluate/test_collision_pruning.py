"""The pair-pruned collision metrics against brute force over every pair (no pruning), on
random crowds dense enough that many pairs sit at the thresholds, with gaps in the truth."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sfmgnet.evaluate.metrics import (
    NEAR_COLLISION_M,
    TRAJNET_INTERPOLATION_PARTS,
    TRAJNET_PERSON_RADIUS_M,
    near_collisions,
    trajnet_collision_rates,
)


def brute_near_collisions(positions: np.ndarray, valid: np.ndarray) -> np.ndarray:
    n_scenes, n_agents, n_steps = positions.shape[:3]
    hits = np.zeros((n_scenes, n_steps), bool)
    for s in range(n_scenes):
        for a in range(n_agents):
            for b in range(a + 1, n_agents):
                gap = np.linalg.norm(positions[s, a] - positions[s, b], axis=-1)
                hits[s] |= valid[s, a] & valid[s, b] & (gap < NEAR_COLLISION_M)
    return hits


def brute_collides(primary: np.ndarray, other: np.ndarray, known: np.ndarray) -> bool:
    """Trajnet++'s test, written out: consecutive known frames of the other, both paths
    sampled at the segment's ends and middle."""
    steps = np.flatnonzero(known)
    for start, end in itertools.pairwise(steps):
        for f in np.linspace(0.0, 1.0, TRAJNET_INTERPOLATION_PARTS + 1):
            p = primary[start] + f * (primary[end] - primary[start])
            o = other[start] + f * (other[end] - other[start])
            if np.linalg.norm(p - o) <= 2 * TRAJNET_PERSON_RADIUS_M:
                return True
    return False


def brute_rates(positions, future, future_mask, agent_mask, target_mask) -> tuple[float, float]:
    col1, col2, has_other = [], [], []
    for s, r in zip(*np.nonzero(target_mask), strict=True):
        others = [k for k in range(agent_mask.shape[1]) if k != r]
        predicted = [k for k in others if agent_mask[s, k]]
        has_other.append(bool(predicted))
        every = np.ones(positions.shape[2], bool)
        col1.append(any(brute_collides(positions[s, r], positions[s, k], every)
                        for k in predicted))
        col2.append(any(brute_collides(positions[s, r], future[s, k], future_mask[s, k])
                        for k in others))
    col1_arr, other = np.array(col1), np.array(has_other)
    return 100 * col1_arr[other].mean(), 100 * np.mean(col2)


def crowd(seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n_scenes, n_agents, n_steps = 6, 9, 12
    start = rng.uniform(0, 1.2, (n_scenes, n_agents, 1, 2))
    step = rng.normal(0, 0.08, (n_scenes, n_agents, 1, 2))
    positions = start + step * np.arange(1, n_steps + 1)[None, None, :, None]
    future = positions + rng.normal(0, 0.1, positions.shape)
    agent_mask = rng.random((n_scenes, n_agents)) < 0.85
    future_mask = (rng.random((n_scenes, n_agents, n_steps)) < 0.8) & agent_mask[..., None]
    target_mask = agent_mask & future_mask.all(axis=-1) | (agent_mask & (rng.random(
        (n_scenes, n_agents)) < 0.3))
    return {"positions": positions, "future": future, "future_mask": future_mask,
            "agent_mask": agent_mask, "target_mask": target_mask}


@pytest.mark.parametrize("seed", range(4))
def test_pruned_near_collisions_are_brute_forces(seed):
    c = crowd(seed)
    valid = c["future_mask"]
    expected = brute_near_collisions(c["future"], valid)
    assert expected.any() and not expected.all()  # the case has both
    np.testing.assert_array_equal(near_collisions(c["future"], valid), expected)


@pytest.mark.parametrize("seed", range(4))
def test_pruned_trajnet_rates_are_brute_forces(seed):
    c = crowd(seed)
    rates = trajnet_collision_rates(c["positions"], c["future"], c["future_mask"],
                                    c["agent_mask"], c["target_mask"])
    col1, col2 = brute_rates(c["positions"], c["future"], c["future_mask"], c["agent_mask"],
                             c["target_mask"])
    assert 0 < col1 < 100 and 0 < col2 < 100  # both outcomes occur
    assert rates["col1"] == pytest.approx(col1, abs=1e-12)
    assert rates["col2"] == pytest.approx(col2, abs=1e-12)


def test_a_pair_just_inside_the_threshold_is_kept():
    """Two walkers side by side 0.1999 m apart: inside Trajnet++'s 0.2 m, outside 0.1 m."""
    path = np.stack([np.linspace(0, 4.4, 12), np.zeros(12)], axis=-1)
    positions = np.stack([path, path + np.array([0.0, 0.1999])])[None]
    mask = np.ones((1, 2), bool)
    rates = trajnet_collision_rates(positions, positions, np.ones((1, 2, 12), bool), mask, mask)
    assert rates["col1"] == 100.0 and rates["col2"] == 100.0
    assert not near_collisions(positions, np.ones((1, 2, 12), bool)).any()
