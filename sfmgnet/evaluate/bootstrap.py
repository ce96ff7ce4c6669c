"""Confidence intervals that respect the protocol's overlap: a block bootstrap over start
frames.

Consecutive start frames share 19 of their 20 annotation steps, so windows are far from
independent and a plain bootstrap over windows is too confident. This one resamples whole
blocks of ``BLOCK_ENTRIES`` consecutive scene entries (start frames, in recording order) with
replacement, circularly (Politis & Romano's circular block bootstrap), keeping every window of a
drawn entry, and reports the percentile interval of a ratio of means: a ratio between two
predictors on the same windows, or with and without a plan.

Reference:
    Politis & Romano (1992), A circular block-resampling procedure for stationary data, in
    Exploring the Limits of Bootstrap, Wiley.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from sfmgnet.evaluate.windows import PROTOCOL_STEPS

#: Scene entries per block: one window's length in annotation steps (20), past which two
#: windows of a track share no annotation.
BLOCK_ENTRIES: Final = PROTOCOL_STEPS
#: Bootstrap replicates.
DEFAULT_REPLICATES: Final = 2000
#: Two-sided coverage of the reported interval.
DEFAULT_COVERAGE: Final = 0.95


@dataclass(frozen=True)
class RatioInterval:
    """A ratio of means and its block-bootstrap interval."""

    ratio: float
    low: float
    high: float

    def excludes_one(self) -> bool:
        """Whether the difference is outside the noise (the interval does not hold 1)."""
        return self.low > 1.0 or self.high < 1.0

    def to_dict(self) -> dict[str, float]:
        return {"ratio": self.ratio, "low": self.low, "high": self.high}


def ratio_interval(entry: np.ndarray, numerator: np.ndarray, denominator: np.ndarray,
                   n_entries: int, replicates: int = DEFAULT_REPLICATES,
                   coverage: float = DEFAULT_COVERAGE, seed: int = 0) -> RatioInterval:
    """mean(numerator) / mean(denominator) over windows, with its interval.

    Args:
        entry: (N,) scene entry (start frame index, in recording order) of each window;
            numerator, denominator: (N,) per-window values (e.g. two predictors' ADE) [m];
            n_entries: how many entries the batch has (entries without windows count as
            empty blocks' members).

    Raises:
        ValueError: arrays of different lengths, or no windows.
    """
    if not (len(entry) == len(numerator) == len(denominator)):
        raise ValueError(f"entry, numerator, denominator: lengths {len(entry)}, "
                         f"{len(numerator)}, {len(denominator)} differ")
    if not len(entry):
        raise ValueError("entry: no windows to bootstrap")
    top = np.bincount(entry, numerator, minlength=n_entries)
    bottom = np.bincount(entry, denominator, minlength=n_entries)
    rng = np.random.default_rng(seed)
    n_blocks = -(-n_entries // BLOCK_ENTRIES)
    starts = rng.integers(0, n_entries, (replicates, n_blocks))
    drawn = (starts[:, :, None] + np.arange(BLOCK_ENTRIES)) % n_entries
    drawn = drawn.reshape(replicates, -1)[:, :n_entries]
    ratios = top[drawn].sum(axis=1) / np.maximum(bottom[drawn].sum(axis=1), 1e-300)
    tail = (1.0 - coverage) / 2.0
    low, high = np.quantile(ratios, [tail, 1.0 - tail])
    return RatioInterval(float(numerator.sum() / denominator.sum()), float(low), float(high))
