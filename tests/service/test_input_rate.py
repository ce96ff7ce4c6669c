"""A tracker's rate does not change the answer: one stretch of a real recording (eth) fed to a
session at its annotation rate (2.5 Hz), at 10 and 20 Hz, and at 10 and 20 Hz with jittered
timestamps (the same paths, sampled in between), gets the same predictions at the
annotation instants; so the window the graph sees, and the noise statistic it measures from
it and pools over the session's history (one snapshot per 0.4 s), do not depend on how often
or how regularly the tracker reports. Before the session kept
72 observations a track, a 20 Hz track's 2.8 s window reached back only 1.75 s and the
predictions moved by up to 1.8 m (p95 0.46 m)."""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest

from clients.replay import recording_frames
from sfmgnet.data import load_scene

#: Snapshots compared: the first 8 warm the tracks up (2.8 s observed).
WARM_UP = 8


@pytest.fixture(scope="module")
def frames(data_root):
    recording = load_scene(data_root, "eth").recordings[0]
    return recording_frames(recording, 4600, 4900)


def denser(frames: list, per_step: int, jitter_s: float = 0.0) -> list[tuple[dict, bool]]:
    """Snapshots ``per_step`` times per annotation step, the positions on the straight line
    between two annotations at each snapshot's (jittered) time; (snapshot, is an annotation
    instant)."""
    rng = np.random.default_rng(0)
    out = []
    for first, second in itertools.pairwise(frames):
        start = {a["id"]: np.array(a["position"]) for a in first.snapshot["agents"]}
        end = {a["id"]: np.array(a["position"]) for a in second.snapshot["agents"]}
        span = second.timestamp_s - first.timestamp_s
        out.append((first.snapshot, True))
        for k in range(1, per_step):
            share = k / per_step + rng.uniform(-jitter_s, jitter_s) / span
            between = {i: start[i] + share * (end[i] - start[i]) for i in start if i in end}
            snapshot = {key: value for key, value in copy.deepcopy(first.snapshot).items()
                        if key != "obstacles"}
            snapshot["timestamp"] = first.timestamp_s + share * span
            snapshot["agents"] = [{"id": i, "position": p.tolist()} for i, p in between.items()]
            snapshot["groups"] = [kept for group in first.snapshot["groups"]
                                  if len(kept := [m for m in group if m in between]) > 1]
            out.append((snapshot, False))
    out.append((frames[-1].snapshot, True))
    return out


def answers_at_annotations(client, session: str, snapshots: list[tuple[dict, bool]]
                           ) -> list[tuple[dict[str, np.ndarray], dict | None]]:
    """At each annotation instant after the warm-up: each predicted agent's trajectory, and
    the answer's velocity noise (ratio, history pooled)."""
    kept = []
    for snapshot, at_annotation in snapshots:
        response = client.post(f"/v1/sessions/{session}/snapshots", json=snapshot)
        assert response.status_code == 200, response.text
        if at_annotation:
            body = response.json()
            kept.append(({a["id"]: np.array(a["trajectory"]) for a in body["agents"]
                          if a["status"] == "predicted"}, body["velocity_noise"]))
    return kept[WARM_UP:]


@pytest.mark.parametrize(("per_step", "jitter_s"), [(4, 0.0), (8, 0.0), (4, 0.03), (8, 0.015)],
                         ids=["10Hz", "20Hz", "10Hz-jittered", "20Hz-jittered"])
def test_the_rate_and_jitter_of_the_input_do_not_change_the_prediction(client, frames,
                                                                       per_step, jitter_s):
    reference = answers_at_annotations(client, "at-2.5Hz",
                                       [(f.snapshot, True) for f in frames])
    dense = answers_at_annotations(client, f"at-{per_step}-{jitter_s}",
                                   denser(frames, per_step, jitter_s))
    compared = 0
    for (expected, expected_noise), (got, got_noise) in zip(reference, dense, strict=True):
        assert set(got) == set(expected)
        if expected:  # the statistic: the same ratio from the same pooled snapshots
            assert got_noise["history_snapshots"] == expected_noise["history_snapshots"]
            assert got_noise["ratio"] == pytest.approx(expected_noise["ratio"], rel=1e-9,
                                                       abs=1e-12)
        for agent_id, trajectory in expected.items():
            np.testing.assert_allclose(got[agent_id], trajectory, atol=1e-6)
            compared += 1
    assert compared > 100
    assert reference[-1][1]["history_snapshots"] >= WARM_UP  # the history is really pooled
