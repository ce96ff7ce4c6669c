"""The closest approach of two walkers (sfmgnet.physics.closest_approach), by hand."""

from __future__ import annotations

import math

import torch

from sfmgnet.physics.closest_approach import SIDESTEP_BIAS_M, closest_approach

DTYPE = torch.float64


def approach(offset, relative_velocity, max_time_s=4.8):
    return closest_approach(torch.tensor([offset], dtype=DTYPE),
                            torch.tensor([relative_velocity], dtype=DTYPE), max_time_s)


def test_a_head_on_pair_offset_sideways_meets_in_two_seconds_at_their_offset():
    # α at (0, 0) walking +x at 1 m/s, β at (4, 0.3) walking −x at 1 m/s:
    # r = (−4, −0.3), u = (2, 0): t* = −r·u/|u|² = 8/4 = 2 s, s = r + 2u = (0, −0.3).
    a = approach((-4.0, -0.3), (2.0, 0.0))
    assert math.isclose(a.time_s.item(), 2.0, abs_tol=1e-6)
    torch.testing.assert_close(a.separation[0], torch.tensor([0.0, -0.3], dtype=DTYPE),
                               atol=1e-6, rtol=0)
    assert math.isclose(a.distance_m.item(), 0.3, abs_tol=1e-6)
    # c = −r·u / (|r||u|) = 8 / (√16.09 · 2)
    assert math.isclose(a.closing.item(), 8 / (math.sqrt(16.09) * 2), rel_tol=1e-6)
    # The force direction is s's own (the sidestep term is ε e^(−0.3/ε) ≈ 1e-4 m).
    torch.testing.assert_close(a.direction[0], torch.tensor([0.0, -1.0], dtype=DTYPE),
                               atol=1e-3, rtol=0)


def test_a_receding_pair_is_at_its_closest_now_and_does_not_close_in():
    a = approach((-4.0, -0.3), (-2.0, 0.0))
    assert a.time_s.item() == 0.0 and a.closing.item() == 0.0
    torch.testing.assert_close(a.separation[0], torch.tensor([-4.0, -0.3], dtype=DTYPE))


def test_a_pair_at_rest_relative_to_each_other_has_no_approach():
    a = approach((1.0, 0.5), (0.0, 0.0))
    assert a.time_s.item() == 0.0 and a.closing.item() == 0.0
    assert math.isclose(a.distance_m.item(), math.hypot(1.0, 0.5), rel_tol=1e-9)


def test_an_approach_past_the_look_ahead_is_taken_at_it():
    # t* would be 20 s: clamped at 4.8 s, s = r + 4.8 u.
    a = approach((-40.0, 1.0), (2.0, 0.0))
    assert math.isclose(a.time_s.item(), 4.8, rel_tol=1e-9)
    assert math.isclose(a.distance_m.item(), math.hypot(-40.0 + 9.6, 1.0), rel_tol=1e-9)


def test_an_exactly_head_on_pair_steps_each_to_its_right():
    # α moving +x towards β moving −x on the same line: s = 0, so the direction is the
    # quarter turn to the right of each one's relative motion: −y for α, +y for β.
    alpha = approach((-4.0, 0.0), (2.0, 0.0))
    beta = approach((4.0, 0.0), (-2.0, 0.0))
    # (|u|² is floored at 1e-6 m²/s², so t* falls 1e-6 s short of the exact meeting.)
    assert alpha.distance_m.item() < 1e-5 and beta.distance_m.item() < 1e-5
    torch.testing.assert_close(alpha.direction[0], torch.tensor([0.0, -1.0], dtype=DTYPE),
                               atol=1e-4, rtol=0)
    torch.testing.assert_close(beta.direction[0], torch.tensor([0.0, 1.0], dtype=DTYPE),
                               atol=1e-4, rtol=0)


def test_the_sidestep_fades_with_the_distance_at_closest_approach():
    # s = (0, +0.05) against a bias of ε e^(−1) to the right (−y): the direction keeps s's
    # side; at 0.5 m the bias is ε e^(−10), nothing.
    near = approach((-4.0, 0.05), (2.0, 0.0))
    assert near.direction[0, 1].item() > 0.9
    tilt = math.atan2(SIDESTEP_BIAS_M * math.exp(-1.0), 0.05)
    assert math.isclose(near.direction[0, 0].item(), 0.0, abs_tol=1e-4)
    assert near.direction[0, 1].item() > math.cos(tilt) - 1e-9
    far = approach((-4.0, 0.5), (2.0, 0.0))
    torch.testing.assert_close(far.direction[0], torch.tensor([0.0, 1.0], dtype=DTYPE),
                               atol=1e-5, rtol=0)
