"""Observed tracks resampled to the network's window (numpy only, so the service can use it).

The one implementation of this resampling: evaluation (0.4 s annotations), training on
annotation-like samples and the service (snapshots at whatever timestamps clients send) all
call :func:`resample_windows`.
"""

from __future__ import annotations

import numpy as np

from sfmgnet.contract import SIM_STEP_S
from sfmgnet.engine_contract import WINDOW_STEPS

#: Observations an agent needs before it can be predicted (two give a velocity).
MIN_OBSERVATIONS = 2


def resample_windows(times_s: np.ndarray, positions: np.ndarray, known: np.ndarray,
                     now_s: np.ndarray | float, n_steps: int = WINDOW_STEPS,
                     dt_s: float = SIM_STEP_S) -> np.ndarray:
    """Positions at ``now − (n − 1 − k) dt`` for k = 0..n − 1, by linear interpolation between
    the known observations around each sample time; before the first observation and after the
    last, extrapolated at constant velocity along the first (last) observed displacement.

    Args:
        times_s: (..., T) observation times [s], increasing along T where known.
        positions: (..., T, 2) [m]; known: (..., T) bool, at least two True per track.
        now_s: (...) or scalar, the time the window ends at [s].

    Returns:
        (..., n_steps, 2) positions [m].
    """
    times_s = np.asarray(times_s, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64)
    known = np.asarray(known, dtype=bool)
    if (known.sum(axis=-1) < MIN_OBSERVATIONS).any():
        raise ValueError(f"every track needs at least {MIN_OBSERVATIONS} known observations")
    n_obs = times_s.shape[-1]
    now = np.broadcast_to(np.asarray(now_s, dtype=np.float64), times_s.shape[:-1])
    sample = now[..., None] - (n_steps - 1 - np.arange(n_steps)) * dt_s  # (..., n)
    index = np.arange(n_obs)
    t = times_s[..., None, :]  # (..., 1, T)
    k = known[..., None, :]
    at_or_before = k & (t <= sample[..., None] + 1e-9)
    lower = np.where(at_or_before, index, -1).max(axis=-1)  # (..., n)
    upper = np.where(k & ~at_or_before, index, n_obs).min(axis=-1)
    # Extrapolation uses the first two (last two) known observations.
    ranked = np.where(known, index, n_obs)
    first = np.sort(ranked, axis=-1)[..., :2]  # (..., 2)
    last = np.sort(np.where(known, index, -1), axis=-1)[..., -2:]
    before = lower < 0
    after = upper >= n_obs
    lo = np.where(before, first[..., :1], np.where(after, last[..., :1], lower))
    hi = np.where(before, first[..., 1:], np.where(after, last[..., 1:], upper))
    t_lo = np.take_along_axis(times_s, lo, axis=-1)
    t_hi = np.take_along_axis(times_s, hi, axis=-1)
    p_lo = np.take_along_axis(positions, lo[..., None], axis=-2)
    p_hi = np.take_along_axis(positions, hi[..., None], axis=-2)
    span = np.where(t_hi > t_lo, t_hi - t_lo, 1.0)
    fraction = (sample - t_lo) / span
    return p_lo + fraction[..., None] * (p_hi - p_lo)


def heading_directions(times_s: np.ndarray, positions: np.ndarray, known: np.ndarray,
                       now_s: np.ndarray | float, span_s: float) -> np.ndarray:
    """Unit direction of the displacement over the last ``span_s`` seconds before ``now``
    (resampled like the window); zero for a track that did not move.

    Returns:
        (..., 2).
    """
    ends = resample_windows(times_s, positions, known, now_s, n_steps=2, dt_s=span_s)
    step = ends[..., 1, :] - ends[..., 0, :]
    norm = np.linalg.norm(step, axis=-1, keepdims=True)
    return np.where(norm > 1e-9, step / np.maximum(norm, 1e-9), 0.0)


def _on_grid(known: np.ndarray, step_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times of tracks annotated every ``step_s`` (T,) steps, and a known mask every track can
    be resampled with: tracks with fewer than two known observations (padding, or seen once)
    get two fake ones at the end and are reported as not ``usable``.

    Returns:
        (times (..., T) [s], safe_known (..., T), usable (...)).
    """
    usable = known.sum(axis=-1) >= MIN_OBSERVATIONS
    n_steps = known.shape[-1]
    times = np.broadcast_to(np.arange(n_steps) * step_s, known.shape)
    safe_known = np.where(usable[..., None], known, np.arange(n_steps) >= n_steps - 2)
    return times, safe_known, usable


def grid_windows(positions: np.ndarray, known: np.ndarray, step_s: float,
                 n_steps: int = WINDOW_STEPS, dt_s: float = SIM_STEP_S) -> np.ndarray:
    """:func:`resample_windows` of tracks annotated every ``step_s``, ending at the last step;
    zeros for tracks with fewer than two known observations.

    Args:
        positions: (..., T, 2) [m]; known: (..., T) bool.

    Returns:
        (..., n_steps, 2) [m].
    """
    times, safe_known, usable = _on_grid(known, step_s)
    window = resample_windows(times, positions, safe_known, times[..., -1], n_steps, dt_s)
    return np.where(usable[..., None, None], window, 0.0)


def grid_heading_directions(positions: np.ndarray, known: np.ndarray, step_s: float,
                            span_s: float) -> np.ndarray:
    """:func:`heading_directions` of tracks annotated every ``step_s``, at the last step; zero
    for tracks with fewer than two known observations.

    Returns:
        (..., 2).
    """
    times, safe_known, usable = _on_grid(known, step_s)
    direction = heading_directions(times, positions, safe_known, times[..., -1], span_s)
    return np.where(usable[..., None], direction, 0.0)
