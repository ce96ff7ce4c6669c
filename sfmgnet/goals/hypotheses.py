"""Goal hypotheses: endpoints of constant-turn-rate-and-velocity (CTRV) rollouts.

From a walker's position and heading, K arcs of equal length with turn rates spread
symmetrically around zero; each arc's endpoint is one candidate goal. numpy only.
"""

from __future__ import annotations

import numpy as np

#: Below this total turn an arc is treated as straight [rad] (sin Δ / Δ → 1).
_STRAIGHT_TURN_RAD = 1e-9


def turn_angles(n_hypotheses: int, max_turn_rad: float) -> np.ndarray:
    """The K total turns over the horizon, symmetric around 0: (K,) [rad]."""
    if n_hypotheses == 1:
        return np.zeros(1)
    return np.linspace(-max_turn_rad, max_turn_rad, n_hypotheses)


def ctrv_endpoints(position: np.ndarray, heading_rad: np.ndarray, turns_rad: np.ndarray,
                   arc_length_m: float) -> np.ndarray:
    """Endpoints of CTRV arcs.

    A walker at speed s = L / T turning at ω = Δ / T for T seconds covers an arc of length L
    and total turn Δ. In its own frame (x ahead, y left) the endpoint is
    (L sin Δ / Δ, L (1 − cos Δ) / Δ), the straight (L, 0) at Δ = 0.

    Args:
        position: (N, 2) [m]; heading_rad: (N,) [rad]; turns_rad: (K,) total turns Δ [rad].
        arc_length_m: L [m].

    Returns:
        (N, K, 2) endpoints [m].
    """
    turn = turns_rad[None, :]
    straight = np.abs(turn) < _STRAIGHT_TURN_RAD
    safe = np.where(straight, 1.0, turn)
    ahead = np.where(straight, arc_length_m, arc_length_m * np.sin(safe) / safe)
    left = np.where(straight, 0.0, arc_length_m * (1 - np.cos(safe)) / safe)
    cos_h, sin_h = np.cos(heading_rad)[:, None], np.sin(heading_rad)[:, None]
    x = position[:, None, 0] + ahead * cos_h - left * sin_h
    y = position[:, None, 1] + ahead * sin_h + left * cos_h
    return np.stack([x, y], axis=-1)
