"""The replay's clock: when each message of a recording is due."""

from __future__ import annotations

import time

import pytest

from clients.replay import Pacer


def test_messages_are_due_at_speed_times_their_own_clock():
    pacer = Pacer(speed=2.0)
    first = pacer.wait(100.0)
    second = pacer.wait(100.2)  # 0.2 s of the recording at twice real time: 0.1 s later
    assert second - first == pytest.approx(0.1, abs=1e-9)
    assert time.perf_counter() >= second  # it slept until then


def test_speed_zero_is_due_at_once_and_a_negative_speed_is_refused():
    pacer = Pacer(speed=0.0)
    before = time.perf_counter()
    pacer.wait(0.0)
    due = pacer.wait(1000.0)
    assert before <= due <= time.perf_counter()
    with pytest.raises(ValueError, match="speed: must be >= 0"):
        Pacer(speed=-1.0)
