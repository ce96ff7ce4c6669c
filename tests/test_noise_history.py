"""The session's noise history: one scene per 0.4 s bin, the last 30 s, never the scene itself
(sfmgnet/noise_history.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.noise_history import HISTORY_BINS, NoiseHistory, time_bin


def test_a_scene_pools_the_bins_before_its_own_and_never_itself() -> None:
    history = NoiseHistory().with_scene(0.0, np.array([1.0, -0.5]))
    assert history.pooled(0.0).tolist() == [0.0, 0.0]  # its own bin: not pooled
    assert history.pooled(0.4).tolist() == [1.0, -0.5]
    history = history.with_scene(0.4, np.array([2.0, 0.5]))
    assert history.pooled(0.8).tolist() == [3.0, 0.0]
    assert history.pooled_bins(0.8) == 2


def test_a_bin_keeps_its_first_snapshot() -> None:
    at_10_hz = NoiseHistory()
    for k in range(4):  # four snapshots 0.1 s apart: one bin, the one at 0 s kept
        at_10_hz = at_10_hz.with_scene(0.1 * k, np.array([1.0 + k, 0.0]))
    assert len(at_10_hz.bins) == 1
    assert at_10_hz.pooled(0.4).tolist() == [1.0, 0.0]


def test_bins_older_than_30_s_drop_out_and_the_state_stays_bounded() -> None:
    history = NoiseHistory()
    for k in range(400):  # 40 s at 10 Hz
        history = history.with_scene(0.1 * k, np.array([1.0, 0.0]))
    assert len(history.bins) <= HISTORY_BINS
    now = 40.0
    assert history.pooled(now)[0] == pytest.approx(
        sum(1 for b, _, _ in history.bins if time_bin(now) - HISTORY_BINS <= b < time_bin(now)))
    assert history.pooled(now + 31.0).tolist() == [0.0, 0.0]  # all of it too old


def test_bin_edges_are_not_lost_to_rounding() -> None:
    assert time_bin(0.8) == 2 and time_bin(1.2) == 3 and time_bin(-0.4) == -1
    assert time_bin(184.5, origin_s=184.1) == 1  # counted from the first scene kept


def test_state_round_trips_and_bad_sums_are_refused() -> None:
    history = NoiseHistory().with_scene(1.0, np.array([0.25, -0.125]))
    assert NoiseHistory.from_state(history.to_state()) == history
    assert NoiseHistory.from_state(None) == NoiseHistory()
    with pytest.raises(ValueError, match="noise_sums"):
        history.with_scene(2.0, np.array([np.nan, 0.0]))


def test_bins_count_from_the_first_scene_so_a_faster_client_pools_the_same_scenes() -> None:
    """A 2.5 Hz client whose instants are not multiples of 0.4 s, and a 10 Hz one that
    starts with it: each bin's first scene is the 2.5 Hz one's."""
    slow, fast = NoiseHistory(), NoiseHistory()
    for k in range(10):
        slow = slow.with_scene(100.1 + 0.4 * k, np.array([float(k), 0.0]))
        for j in range(4):
            fast = fast.with_scene(100.1 + 0.4 * k + 0.1 * j,
                                   np.array([float(k) if j == 0 else -1.0, 0.0]))
    assert fast == slow


def test_an_anchor_fixes_the_bins_before_the_first_pooled_scene() -> None:
    anchored = NoiseHistory().anchored(10.0).anchored(10.1)  # the first anchor stays
    assert anchored.origin_s == 10.0
    history = anchored.with_scene(10.1, np.array([1.0, 0.0]))  # bin 0, not a new origin
    assert history.bins == ((0, 1.0, 0.0),)
    assert history.with_scene(10.3, np.array([5.0, 0.0])) == history  # still bin 0


def test_a_scene_without_second_differences_holds_its_bin_but_is_not_counted() -> None:
    """A faster client sees bent tracks sooner within a bin; the bin stays its first scene's,
    as a slower client's is."""
    history = NoiseHistory().with_scene(0.0, np.zeros(2))  # tracks of two observations
    assert history.with_scene(0.2, np.array([1.0, 0.0])) == history
    assert history.pooled_bins(0.4) == 0 and history.pooled(0.4).tolist() == [0.0, 0.0]


def test_timed_bins_rebuild_a_history_that_pools_the_same() -> None:
    history = NoiseHistory().anchored(5.05)
    for k in (1, 2, 4, 7):
        history = history.with_scene(5.05 + 0.4 * k + 0.1, np.array([0.1 * k, -0.01 * k]))
    rebuilt = NoiseHistory.from_timed_bins(history.timed_bins())
    for t in (5.5, 6.0, 7.9, 8.3, 20.0, 40.0):
        assert rebuilt.pooled(t).tolist() == history.pooled(t).tolist()
        assert rebuilt.pooled_bins(t) == history.pooled_bins(t)
