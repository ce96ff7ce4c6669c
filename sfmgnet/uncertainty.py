"""How far each predicted position may be off: a 2×2 covariance per step, computed from a
prediction and the window it was predicted from (numpy only: the engine, the service and
``sfmgnet evaluate`` all call :func:`position_covariance`; torch never).

The covariance is a Gaussian in the frame of the predicted path at each step: along it (the
unit vector from "now" to the predicted position, where speed errors show) and across it
(heading errors), the two variances each a non-negative combination of four features of the
agent

- 1: a floor (annotation noise, small manoeuvres) [m²];
- s²: the predicted speed over the first 0.4 s [m²/s²] (a faster walker's errors grow faster);
- m²: the mean squared second difference of its own observed 0.4 s track [m²] (a walker
  that has been changing its velocity keeps doing so, and a noisily annotated one is noisy);
- θ² s²: the heading change over its observed track (between its displacements 1.6 s apart)
  squared, times s² [rad² m²/s²] (one who has been turning).

with one coefficient vector per horizon step and axis (:class:`SpreadCalibration`), fitted by
the Gaussian likelihood of the truth on the model's training scenes
(:mod:`sfmgnet.train.spread_calibration`) and stored in the model card. A mode's covariance is
the same function of the mode's own positions times ``mode_variance_scale``, fitted on the
mixture's likelihood.

Real errors are heavier-tailed than a Gaussian (docs/experiments.md measures by how much): a
likelihood fit makes the 50 % ellipse cover more than half of the truths and the 90 % one
about nine in ten.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from sfmgnet.contract import ANNOTATION_STEP_S, HORIZON_STEPS, SIM_STEPS_PER_ANNOTATION

#: Names of the features, in the order of a coefficient vector.
SPREAD_FEATURES: Final = ("floor", "speed_sq", "track_second_difference_sq", "turn_speed_sq")
#: Annotated positions of the observed track the features read (2.8 s at 0.4 s).
TRACK_POSITIONS: Final = 8
#: Window positions at 0.1 s that hold them.
TRACK_WINDOW_STEPS: Final = (TRACK_POSITIONS - 1) * SIM_STEPS_PER_ANNOTATION + 1
#: Below this displacement from "now" [m] the along/across frame is the x/y axes.
_MIN_DISPLACEMENT_M: Final = 1e-6
#: Added to every variance [m²]: a position is never known to better than a millimetre.
VARIANCE_FLOOR_M2: Final = 1e-6


@dataclass(frozen=True)
class SpreadCalibration:
    """Coefficients of the along- and across-path variances.

    Attributes:
        along, across: (12, 4) non-negative coefficients per horizon step of the features
            ``SPREAD_FEATURES`` [m² per unit of the feature].
        mode_variance_scale: a mode's covariance is this times the single-future function's
            of its positions (dimensionless, > 0).
        cv_spread_mps: the constant-velocity baseline's σ_t = this × t, fitted on the same
            scenes [m/s] (``sfmgnet evaluate``'s ``cv-spread``).
        scenes: the scenes it was fitted on.
    """

    along: np.ndarray
    across: np.ndarray
    mode_variance_scale: float = 1.0
    cv_spread_mps: float = 0.2
    scenes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        shape = (HORIZON_STEPS, len(SPREAD_FEATURES))
        for name in ("along", "across"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape:
                raise ValueError(f"spread calibration: {name} of shape {value.shape}, "
                                 f"expected {shape}")
            if not (np.isfinite(value).all() and (value >= 0).all()):
                raise ValueError(f"spread calibration: {name} must be finite and >= 0")
            object.__setattr__(self, name, value)
        for name in ("mode_variance_scale", "cv_spread_mps"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"spread calibration: {name} {value!r} must be > 0")

    def to_dict(self) -> dict[str, Any]:
        return {"features": list(SPREAD_FEATURES), "along": self.along.tolist(),
                "across": self.across.tolist(),
                "mode_variance_scale": self.mode_variance_scale,
                "cv_spread_mps": self.cv_spread_mps, "scenes": list(self.scenes)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SpreadCalibration:
        """Raises ValueError naming what is wrong (KeyError for a missing key)."""
        if list(data.get("features", SPREAD_FEATURES)) != list(SPREAD_FEATURES):
            raise ValueError(f"spread calibration: features {data.get('features')!r}, "
                             f"expected {list(SPREAD_FEATURES)}")
        return cls(np.asarray(data["along"], dtype=np.float64),
                   np.asarray(data["across"], dtype=np.float64),
                   float(data.get("mode_variance_scale", 1.0)),
                   float(data.get("cv_spread_mps", 0.2)),
                   tuple(str(s) for s in data.get("scenes", ())))


def spread_features(window: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(..., 4) the features of ``SPREAD_FEATURES`` of each agent.

    Args:
        window: (..., n ≥ 29, 2) its observed positions at 0.1 s, the last "now" [m];
        positions: (..., h ≥ 1, 2) its predicted positions every 0.4 s [m].
    """
    n = window.shape[-2]
    if n < TRACK_WINDOW_STEPS:
        raise ValueError(f"window: {n} positions, the spread needs at least "
                         f"{TRACK_WINDOW_STEPS} (2.8 s at 0.1 s)")
    track = window[..., n - TRACK_WINDOW_STEPS::SIM_STEPS_PER_ANNOTATION, :]  # (..., 8, 2)
    step = np.diff(track, axis=-2)  # (..., 7, 2)
    second = np.diff(step, axis=-2)
    second_sq = (second ** 2).sum(-1).mean(-1)
    first, last = step[..., 3, :], step[..., 6, :]
    turn = np.arctan2(first[..., 0] * last[..., 1] - first[..., 1] * last[..., 0],
                      (first * last).sum(-1))
    speed_sq = ((positions[..., 0, :] - window[..., -1, :]) ** 2).sum(-1) / ANNOTATION_STEP_S ** 2
    return np.stack([np.ones_like(speed_sq), speed_sq, second_sq, turn ** 2 * speed_sq], -1)


def path_frame(window: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(..., h, 2) the unit vector along the predicted path at each step: from "now" (the
    window's last position) to the predicted position, e_x where they coincide."""
    ahead = positions - window[..., -1:, :]
    length = np.sqrt((ahead ** 2).sum(-1, keepdims=True))
    unit_x = np.zeros_like(ahead)
    unit_x[..., 0] = 1.0
    return np.where(length > _MIN_DISPLACEMENT_M, ahead / np.maximum(length, 1e-300), unit_x)


def covariance_from_axes(along: np.ndarray, variance_along: np.ndarray,
                         variance_across: np.ndarray) -> np.ndarray:
    """(..., 3) σxx, σxy, σyy [m²] of variances ``variance_along`` along the unit vectors
    ``along`` (..., 2) and ``variance_across`` across them."""
    cx, cy = along[..., 0], along[..., 1]
    return np.stack([variance_along * cx * cx + variance_across * cy * cy,
                     (variance_along - variance_across) * cx * cy,
                     variance_along * cy * cy + variance_across * cx * cx], -1)


def axis_variances(calibration: SpreadCalibration, features: np.ndarray, steps: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(..., steps) variances along and across the path [m²] of agents with ``features``."""
    along = features @ calibration.along[:steps].T + VARIANCE_FLOOR_M2
    across = features @ calibration.across[:steps].T + VARIANCE_FLOOR_M2
    return along, across


def position_covariance(calibration: SpreadCalibration, window: np.ndarray,
                        positions: np.ndarray, variance_scale: float | np.ndarray = 1.0
                        ) -> np.ndarray:
    """(..., h, 3) σxx, σxy, σyy [m²] of each predicted position.

    Args:
        window: (..., n ≥ 29, 2) the observed positions at 0.1 s the prediction started from;
        positions: (..., h, 2) the prediction (h ≤ 12 steps of 0.4 s) [m];
        variance_scale: times every variance (a mode's ``mode_variance_scale``), or an
            array that broadcasts against (..., h) (one per scene of a batch).
    """
    steps = positions.shape[-2]
    along, across = axis_variances(calibration, spread_features(window, positions), steps)
    return covariance_from_axes(path_frame(window, positions), variance_scale * along,
                                variance_scale * across)


def isotropic_covariance(sigma_m: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """(*shape, h, 3) σ_t² I for σ_t (h,) [m] of each step."""
    variance = np.broadcast_to(sigma_m ** 2, (*shape, len(sigma_m)))
    zero = np.zeros_like(variance)
    return np.stack([variance, zero, variance], -1)


def mahalanobis_sq(residual: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """(...,) rᵀ Σ⁻¹ r of residuals (..., 2) [m] under covariances (..., 3) σxx, σxy, σyy."""
    sxx, sxy, syy = covariance[..., 0], covariance[..., 1], covariance[..., 2]
    det = sxx * syy - sxy * sxy
    x, y = residual[..., 0], residual[..., 1]
    return (syy * x * x - 2.0 * sxy * x * y + sxx * y * y) / det


def gaussian_log_density(residual: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """(...,) log N(r; 0, Σ) [nats, densities per m²]."""
    det = covariance[..., 0] * covariance[..., 2] - covariance[..., 1] ** 2
    return -0.5 * mahalanobis_sq(residual, covariance) - 0.5 * np.log(det) - np.log(2 * np.pi)


def ellipse_radius_sq(probability: float | np.ndarray) -> float | np.ndarray:
    """The Mahalanobis radius² of the ellipse that holds ``probability`` of a 2-D Gaussian:
    −2 ln(1 − p) (1.386 for 50 %, 4.605 for 90 %)."""
    return -2.0 * np.log1p(-np.asarray(probability, dtype=np.float64))


def spread_path_for(model_path: Path) -> Path:
    """Where a model's spread calibration lives: ``models/sfmgnet.pt`` →
    ``models/sfmgnet.spread.json`` (``sfmgnet calibrate-spread`` writes it)."""
    return Path(model_path).with_suffix(".spread.json")


def load_spread_calibration(path: Path) -> SpreadCalibration:
    """Raises FileNotFoundError, or ValueError for a file that is not a spread calibration."""
    try:
        data = json.loads(Path(path).read_text())
        return SpreadCalibration.from_dict(data["spread_calibration"])
    except (KeyError, TypeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a spread calibration ({error})") from error
