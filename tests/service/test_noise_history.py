"""A session pools the velocity filter's noise statistic over what it has seen: one person
alone in a snapshot gets the scene's estimate, a stateless request its own tracks'; the
history survives the Redis store's JSON; the engine's graph and compiled paths agree on it."""

from __future__ import annotations

import numpy as np
import pytest

from service.core.redis_store import session_from_json, session_to_json
from service.core.sessions import new_session, with_noise_sums
from sfmgnet.config import GoalConfig
from sfmgnet.engine import SceneInput


def noisy_walkers(n: int, seed: int, noise_m: float = 0.01) -> np.ndarray:
    """(n, 29, 2) windows at 0.1 s of walkers at about 1.2 m/s whose velocity changes by
    0.1 m/s a step, annotated with white noise every 0.4 s (the positions in between on
    straight lines, as a resampled track is)."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(-np.pi, np.pi, n)
    velocity = (1.2 * np.stack([np.cos(heading), np.sin(heading)], -1)[:, None]
                + np.cumsum(rng.normal(0, 0.1, (n, 7, 2)), axis=1))
    track = (rng.uniform(-4, 4, (n, 1, 2))
             + np.concatenate([np.zeros((n, 1, 2)), np.cumsum(0.4 * velocity, axis=1)], 1)
             + rng.normal(0, noise_m, (n, 8, 2)))
    fine = np.arange(29) / 4.0
    return np.stack([np.stack([np.interp(fine, np.arange(8), track[i, :, k]) for k in (0, 1)],
                              -1) for i in range(n)])


def scene(window: np.ndarray, history: np.ndarray | None = None) -> SceneInput:
    return SceneInput(window, window[:, -1] + 10.0 * (window[:, -1] - window[:, -5]),
                      noise_history=history)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "onnxruntime"])
def test_one_walker_with_the_others_sums_gets_the_crowds_ratio(engine, compiled):
    window = noisy_walkers(6, seed=1)
    if not compiled:
        engine.compiled, saved = type(engine.compiled)([], "off for this test"), engine.compiled
    try:
        [crowd] = engine.predict([scene(window)])
        [others] = engine.predict([scene(window[1:])])
        [alone] = engine.predict([scene(window[:1])])
        [pooled] = engine.predict([scene(window[:1], others.noise_sums)])
    finally:
        if not compiled:
            engine.compiled = saved
    # The sums add over agents, and pooling the others' sums is pooling their tracks.
    np.testing.assert_allclose(alone.noise_sums + others.noise_sums, crowd.noise_sums,
                               rtol=1e-12, atol=1e-15)
    assert pooled.noise_ratio == pytest.approx(crowd.noise_ratio, rel=1e-9)
    assert alone.noise_ratio != pytest.approx(crowd.noise_ratio, rel=1e-3)
    assert 0.5 < crowd.noise_ratio < 50.0  # 1 cm of white noise: smoothing, not the cap
    assert not np.allclose(pooled.positions, alone.positions)


def test_a_zero_history_is_the_stateless_answer(engine):
    window = noisy_walkers(4, seed=2)
    [plain] = engine.predict([scene(window)])
    [zero] = engine.predict([scene(window, np.zeros(2))])
    np.testing.assert_array_equal(plain.positions, zero.positions)
    assert plain.noise_ratio == zero.noise_ratio


def test_the_noise_history_round_trips_through_the_stores_json():
    session = new_session("", "s", None, [], GoalConfig())
    for k in range(5):
        session = with_noise_sums(session, 0.4 * k, np.array([0.01 * (k + 1), -0.003 * k]))
    assert session_from_json(session_to_json(session)).noise_history == session.noise_history
    assert len(session.noise_history.bins) == 5


def snapshot(timestamp: float, positions: np.ndarray, ids: list[str]) -> dict:
    return {"timestamp": timestamp, "agents": [{"id": i, "position": p.tolist()}
                                               for i, p in zip(ids, positions, strict=True)]}


def test_a_person_seen_alone_after_a_crowd_pools_the_crowds_history(client):
    windows = noisy_walkers(6, seed=3)  # the first annotations: < 2.8 s of track before
    annotated = windows[:, ::4]  # (6, 8, 2) the 0.4 s annotations
    ids = [f"p{i}" for i in range(6)]
    for k in range(8):  # a crowd session: everyone, 2.8 s
        response = client.post("/v1/sessions/crowd/snapshots",
                               json=snapshot(0.4 * k, annotated[:, k], ids))
        assert response.status_code == 200, response.text
    crowd = response.json()["velocity_noise"]
    # A second session sees the crowd for its first 2.4 s, then only p0 at 2.8 s.
    for k in range(7):
        client.post("/v1/sessions/later/snapshots", json=snapshot(0.4 * k, annotated[:, k], ids))
    # Only p0 is ready at 2.8 s in "alone" (the others were never seen there).
    alone_history = client.post("/v1/sessions/later/snapshots",
                                json=snapshot(2.8, annotated[:1, 7], ids[:1])).json()
    stateless = client.post("/v1/predict", json={
        "timestamp": 2.8, "agents": [{"id": "p0", "history": [
            [round(0.4 * k, 6), float(x), float(y)] for k, (x, y) in enumerate(annotated[0])]}]})
    assert stateless.status_code == 200, stateless.text
    own = stateless.json()["velocity_noise"]
    assert own["history_snapshots"] == 0
    # The snapshots at 0.8 … 2.4 s: at 0 s everyone was warming up (nothing predicted), at
    # 0.4 s two observations a track make straight windows (no second difference to pool).
    assert alone_history["velocity_noise"]["history_snapshots"] == 5
    assert crowd["history_snapshots"] == 5
    # p0 alone with the history is nearer the crowd's ratio than its own six second
    # differences are (the history holds the others' earlier windows, not this one's).
    ratio = alone_history["velocity_noise"]["ratio"]
    assert abs(ratio - crowd["ratio"]) < abs(own["ratio"] - crowd["ratio"])


def test_sums_that_are_not_finite_leave_the_stored_history_as_it_was():
    session = with_noise_sums(new_session("", "s", None, [], GoalConfig()), 0.0,
                              np.array([0.02, -0.01]))
    after = with_noise_sums(session, 0.4, np.array([np.nan, 0.0]))
    assert after.noise_history == session.noise_history
