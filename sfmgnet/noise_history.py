"""What a session remembers of the velocity filter's noise statistic: the second-difference
sums of the scenes it answered in the last ``NOISE_HISTORY_S`` (numpy and stdlib only; the
service's sessions and ``sfmgnet evaluate --alone`` both keep one, so the two pool alike).

The statistic (sfmgnet/nn/kinematics.py) is a ratio of two sums over 2.8 s tracks; the
exported graph returns a scene's own sums (``noise_sums``) and reads the sums of what came
before (``noise_history``). One person in a snapshot thus gets the scene's estimate, not the
six second differences of their own track. The history keeps one scene per 0.4 s bin of
time (the annotation step, counted from the session's first snapshot, predicted or not):
the first of the bin, later snapshots in it add nothing, so a client at 10 Hz pools the very
scenes a client at 2.5 Hz does (the ones 0.4 s apart from its first) and the same amount of
them, never four overlapping copies of each track; at most
``NOISE_HISTORY_S / 0.4`` bins (75): the state is bounded whatever the rate. A scene is
pooled with the bins strictly before its own: never with itself, never with the future.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from sfmgnet.contract import ANNOTATION_STEP_S, NOISE_HISTORY_S

#: Bins of one ``ANNOTATION_STEP_S`` a history spans.
HISTORY_BINS: Final = round(NOISE_HISTORY_S / ANNOTATION_STEP_S)
#: A scene whose Σ|Δd|² is below this [m²] has no second differences to pool (its tracks are
#: too short or straight: their resampled windows are lines): it holds its bin (the first
#: scene of a bin does, whatever it saw) but is not counted as pooled.
EMPTY_SUMS_M2: Final = 1e-12
#: Rounding slack of a timestamp's bin [bins]: 0.8 s is bin 2, not 1.9999….
_BIN_SLACK: Final = 1e-6


def time_bin(timestamp_s: float, origin_s: float = 0.0) -> int:
    """The 0.4 s bin of a timestamp [s], counted from ``origin_s`` [s]."""
    return math.floor((timestamp_s - origin_s) / ANNOTATION_STEP_S + _BIN_SLACK)


@dataclass(frozen=True)
class NoiseHistory:
    """The sums of the last ``HISTORY_BINS`` bins: (bin, Σ|Δd|² [m²], Σ Δd·Δd' [m²]) each,
    oldest first, the bins counted from ``origin_s``, the time of the first scene kept [s]
    (None: none yet). Frozen: :meth:`with_scene` makes the next one."""

    bins: tuple[tuple[int, float, float], ...] = ()
    origin_s: float | None = None

    def _pooled_bins(self, timestamp_s: float) -> list[tuple[int, float, float]]:
        if self.origin_s is None:
            return []
        now = time_bin(timestamp_s, self.origin_s)
        return [b for b in self.bins if now - HISTORY_BINS <= b[0] < now]

    def pooled(self, timestamp_s: float) -> np.ndarray:
        """(2,) the sums [m²] a scene at ``timestamp_s`` pools with its own: every kept bin
        before its own and at most ``NOISE_HISTORY_S`` older."""
        total = np.zeros(2)
        for _, lag0, lag1 in self._pooled_bins(timestamp_s):
            total += (lag0, lag1)
        return total

    def pooled_bins(self, timestamp_s: float) -> int:
        """How many bins with second differences :meth:`pooled` adds up for a scene at
        ``timestamp_s``."""
        return sum(1 for _, lag0, _ in self._pooled_bins(timestamp_s) if lag0 >= EMPTY_SUMS_M2)

    def anchored(self, timestamp_s: float) -> NoiseHistory:
        """This history with its bins counted from ``timestamp_s`` [s] unless they already
        are from an earlier time (a session's first snapshot anchors them)."""
        return self if self.origin_s is not None else NoiseHistory(self.bins, timestamp_s)

    def with_scene(self, timestamp_s: float, noise_sums: np.ndarray) -> NoiseHistory:
        """The history after a scene at ``timestamp_s`` with its own ``noise_sums`` (2,) [m²]
        (the graph's output): its bin holds it unless it holds an earlier scene already, bins
        too old for any later scene are gone.

        Raises:
            ValueError: ``noise_sums`` is not two finite numbers.
        """
        lag0, lag1 = (float(v) for v in np.asarray(noise_sums, np.float64).reshape(2))
        if not (math.isfinite(lag0) and math.isfinite(lag1)):
            raise ValueError(f"noise_sums: not finite ({lag0}, {lag1})")
        origin = timestamp_s if self.origin_s is None else self.origin_s
        now = time_bin(timestamp_s, origin)
        if any(index == now for index, _, _ in self.bins):
            return self
        kept = [b for b in self.bins if now - HISTORY_BINS < b[0] < now]
        return NoiseHistory((*kept, (now, lag0, lag1)), origin)

    def timed_bins(self) -> list[tuple[float, float, float]]:
        """(start [s], Σ|Δd|² [m²], Σ Δd·Δd' [m²]) of each kept bin, oldest first."""
        if self.origin_s is None:
            return []
        return [(self.origin_s + index * ANNOTATION_STEP_S, lag0, lag1)
                for index, lag0, lag1 in self.bins]

    @classmethod
    def from_timed_bins(cls, bins: list[tuple[float, float, float]]) -> NoiseHistory:
        """A history that pools what the one whose :meth:`timed_bins` are ``bins`` does
        (counted from the first bin's start: bins 0.4 s apart either way)."""
        if not bins:
            return cls()
        origin_s = bins[0][0]
        return cls(tuple((time_bin(start_s, origin_s), lag0, lag1)
                         for start_s, lag0, lag1 in bins), origin_s)

    def to_state(self) -> dict[str, object]:
        """JSON-ready: {"origin_s": …, "bins": [[bin, lag0, lag1], ...]}."""
        return {"origin_s": self.origin_s, "bins": [list(b) for b in self.bins]}

    @classmethod
    def from_state(cls, state: dict[str, object] | None) -> NoiseHistory:
        """The history of :meth:`to_state` (None: none)."""
        if not state:
            return cls()
        bins = state.get("bins") or ()
        origin = state.get("origin_s")
        return cls(tuple((int(b), float(l0), float(l1)) for b, l0, l1 in bins),  # type: ignore[union-attr]
                   None if origin is None else float(origin))  # type: ignore[arg-type]
