"""Several futures per person under the 8/12 protocol: the network's goal modes, the sampled
constant-velocity baseline, and what their probabilities are worth.

Scores of M futures with probabilities p_m (renormalised over the M returned, so they sum to
1; the service also returns the remainder):

- minADE_M / minFDE_M: each target's smallest ADE and smallest FDE over its M futures.
- NLL: −log of the truth's density under the mixture Σ_m p_m Π_t N(y_t; x_mt, σ_t² I), per
  predicted position (the trajectory's log density divided by 12) [nats], with the stated
  spread σ_t = ``spread_mps`` × t (t = 0.4 … 4.8 s) for every predictor alike.
- Calibration: every mode of every target is a (p_m, whether it is the target's best mode
  by ADE) pair; pairs are binned by p_m in tenths, and a bin with at least
  ``MIN_CALIBRATION_PAIRS`` pairs compares its mean p_m with how often its modes were best.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from sfmgnet.config import GoalConfig
from sfmgnet.contract import DEFAULT_MODE_SPREAD_MPS, GOAL_DISTANCE_M
from sfmgnet.evaluate.goals import observed_social_accelerations, window_goal_hypotheses
from sfmgnet.evaluate.graph_predictor import network_inputs
from sfmgnet.evaluate.metrics import mode_displacement_errors
from sfmgnet.evaluate.predictors import Prediction, observed_displacements
from sfmgnet.evaluate.windows import HORIZON_STEPS, OBSERVED_STEPS, WindowBatch
from sfmgnet.goals.modes import ModeCalibration, ModeCandidates, goal_modes, mode_candidates
from sfmgnet.uncertainty import SpreadCalibration, gaussian_log_density, position_covariance

#: Calibration bins with fewer (probability, best) pairs are not judged.
MIN_CALIBRATION_PAIRS = 100
#: The sampled baseline's heading noise (Schöller et al. 2020's CVM-S) [deg].
CV_SAMPLED_HEADING_STD_DEG = 25.0


@dataclass(frozen=True)
class ModePrediction:
    """M futures of every agent slot: positions (S, A, M, 12, 2) [m], probabilities (S, A, M)
    (most probable first; with the remainder, (S, A), they sum to 1); covariance
    (S, A, M, 12, 3) of each position [m²] where the predictor states a spread."""

    positions: np.ndarray
    probabilities: np.ndarray
    remainder: np.ndarray
    covariance: np.ndarray | None = None


class MultimodalPredictor(Protocol):
    name: str

    def predict_modes(self, windows: WindowBatch, n_modes: int) -> ModePrediction: ...


class InputsPredictor(Protocol):
    """A network predictor that rolls out graph-format inputs (sfmgnet and sfmgnet-onnx)."""

    name: str
    ablation: str
    goal_config: GoalConfig
    goal_source: str

    @property
    def window_steps(self) -> int: ...

    @property
    def spread(self) -> SpreadCalibration | None: ...

    def run_inputs(self, inputs: dict[str, np.ndarray]) -> Prediction: ...


@dataclass(frozen=True)
class NetworkModes:
    """A network predictor's M futures (sfmgnet.goals.modes): mode m rolls out every agent of
    a scene toward its own m-th most probable candidate goal, the whole scene at once."""

    predictor: InputsPredictor
    calibration: ModeCalibration

    @property
    def name(self) -> str:
        return self.predictor.name

    def candidates(self, windows: WindowBatch) -> tuple[dict[str, np.ndarray], ModeCandidates]:
        """The graph inputs of the single future and every agent's candidates (flattened
        over (S, A))."""
        p = self.predictor
        inputs = network_inputs(windows, p.goal_config, p.goal_source, p.ablation,
                                p.window_steps)
        found = window_goal_hypotheses(windows, p.goal_config, True,
                                       observed_social_accelerations(windows))
        now = windows.history[:, :, OBSERVED_STEPS - 1]
        n_hyp = found.hypotheses.shape[2]
        return inputs, mode_candidates(now.reshape(-1, 2), inputs["goal"].reshape(-1, 2),
                                       found.position.reshape(-1, 2),
                                       found.hypotheses.reshape(-1, n_hyp, 2),
                                       found.probabilities.reshape(-1, n_hyp), GOAL_DISTANCE_M)

    def rollouts(self, inputs: dict[str, np.ndarray], goal_points: np.ndarray) -> np.ndarray:
        """(S, A, M, 12, 2): the rollout toward each of the (S·A, M, 2) goal points."""
        shape = inputs["agent_mask"].shape
        goals = goal_points.reshape(*shape, -1, 2)
        return np.stack([self.predictor.run_inputs({**inputs, "goal": goals[:, :, m]}).positions
                         for m in range(goals.shape[2])], axis=2)

    def predict_modes(self, windows: WindowBatch, n_modes: int) -> ModePrediction:
        inputs, candidates = self.candidates(windows)
        modes = goal_modes(candidates, n_modes, self.calibration)
        shape = windows.agent_mask.shape
        positions = self.rollouts(inputs, modes.goal_points)
        spread = self.predictor.spread
        covariance = None if spread is None else position_covariance(
            spread, np.broadcast_to(inputs["window"][:, :, None], (
                *positions.shape[:3], *inputs["window"].shape[2:])), positions,
            spread.mode_variance_scale)
        return ModePrediction(positions, modes.probabilities.reshape(*shape, n_modes),
                              modes.remainder.reshape(shape), covariance)


@dataclass(frozen=True)
class SampledConstantVelocity:
    """Constant velocity from the last observed displacement, its heading turned by an angle
    drawn from N(0, ``heading_std_deg``²) for each of M samples, each of probability 1/M: the
    sampled baseline of Schöller et al. 2020 (their CVM-S, 25°). Seeded, so reproducible."""

    name: str = "cv-sampled"
    heading_std_deg: float = CV_SAMPLED_HEADING_STD_DEG
    seed: int = 0

    def predict_modes(self, windows: WindowBatch, n_modes: int) -> ModePrediction:
        step, _ = observed_displacements(windows, 1)
        shape = windows.agent_mask.shape
        angle = np.radians(np.random.default_rng(self.seed).normal(
            0.0, self.heading_std_deg, (*shape, n_modes)))
        cos, sin = np.cos(angle), np.sin(angle)
        turned = np.stack([cos * step[:, :, None, 0] - sin * step[:, :, None, 1],
                           sin * step[:, :, None, 0] + cos * step[:, :, None, 1]], axis=-1)
        now = windows.history[:, :, OBSERVED_STEPS - 1]
        ahead = np.arange(1, HORIZON_STEPS + 1)[:, None]
        positions = now[:, :, None, None, :] + ahead * turned[:, :, :, None, :]
        return ModePrediction(positions, np.full((*shape, n_modes), 1.0 / n_modes),
                              np.zeros(shape))


def horizon_spread_m(spread_mps: float, step_s: float) -> np.ndarray:
    """σ_t of each of the 12 predicted steps [m]."""
    return spread_mps * step_s * np.arange(1, HORIZON_STEPS + 1)


@dataclass
class ModeScores:
    """The scores of one predictor on one scene (see the module docstring)."""

    min_ade: float
    min_fde: float
    nll: float
    windows: int
    calibration: list[dict[str, float]] = field(default_factory=list)
    #: NLL under the predictor's own stated covariances (None: it states none) [nats].
    spread_nll: float | None = None

    @property
    def calibration_gap(self) -> float:
        """Largest |mean probability − frequency of best| over the judged bins (nan: none)."""
        return largest_calibration_gap(self.calibration)

    def as_dict(self) -> dict[str, Any]:
        return {"min_ade": self.min_ade, "min_fde": self.min_fde, "nll": self.nll,
                "windows": self.windows, "calibration": self.calibration,
                "calibration_gap": self.calibration_gap, "spread_nll": self.spread_nll}


def score_modes(prediction: ModePrediction, windows: WindowBatch, spread_mps: float
                ) -> ModeScores:
    """minADE/minFDE, NLL and calibration of ``prediction`` over the targets of ``windows``."""
    target = windows.target_mask
    futures = prediction.positions[target]  # (N, M, 12, 2)
    truth = windows.future[target][:, None]  # (N, 1, 12, 2)
    weight = prediction.probabilities[target]
    weight = weight / np.maximum(weight.sum(axis=1, keepdims=True), 1e-300)
    distance = np.sqrt(((futures - truth) ** 2).sum(-1))  # (N, M, 12)
    ade, fde = mode_displacement_errors(futures, truth[:, 0])
    sigma = horizon_spread_m(spread_mps, windows.step_s)
    log_density = (-(distance**2) / (2 * sigma**2) - np.log(2 * math.pi * sigma**2)).sum(-1)
    log_mixture = mixture_log_density(weight, log_density)
    spread_nll = None
    if prediction.covariance is not None and len(futures):
        stated = gaussian_log_density(futures - truth, prediction.covariance[target]).sum(-1)
        spread_nll = float(-mixture_log_density(weight, stated).mean() / HORIZON_STEPS)
    calibration = calibration_bins(weight, ade)
    n = len(futures)
    return ModeScores(float(ade.min(1).mean()) if n else float("nan"),
                      float(fde.min(1).mean()) if n else float("nan"),
                      float(-log_mixture.mean() / HORIZON_STEPS) if n else float("nan"), n,
                      calibration, spread_nll)


def calibration_bins(weight: np.ndarray, ade: np.ndarray) -> list[dict[str, float]]:
    """The reliability bins of modes with probabilities ``weight`` (N, M), renormalised over
    the M, and ADEs ``ade`` (N, M) [m]: by probability in tenths, each bin's pairs, mean
    probability and how often its modes were their target's best."""
    is_best = np.zeros_like(weight, bool)
    is_best[np.arange(len(ade)), ade.argmin(axis=1)] = True
    bins = []
    # Tenths, a probability on an edge in the bin above it (1e-9: 0.3 is 0.29999… in binary).
    bin_of = np.clip(np.floor(weight * 10 + 1e-9).astype(int), 0, 9)
    for b in range(10):
        members = bin_of == b
        if members.any():
            bins.append({"low": b / 10, "high": (b + 1) / 10, "pairs": int(members.sum()),
                         "probability": float(weight[members].mean()),
                         "frequency": float(is_best[members].mean())})
    return bins


def largest_calibration_gap(bins: Sequence[Mapping[str, float]]) -> float:
    """Largest |mean probability − frequency of best| over the bins with at least
    ``MIN_CALIBRATION_PAIRS`` pairs (nan: none)."""
    gaps = [abs(b["probability"] - b["frequency"]) for b in bins
            if b["pairs"] >= MIN_CALIBRATION_PAIRS]
    return max(gaps) if gaps else float("nan")


def mixture_log_density(weight: np.ndarray, log_density: np.ndarray) -> np.ndarray:
    """(N,) log Σ_m w_m exp(log_density_m) of weights and log densities (N, M)."""
    with np.errstate(divide="ignore"):
        joint = np.log(weight) + log_density
    peak = joint.max(axis=1, keepdims=True)
    return peak[:, 0] + np.log(np.exp(joint - peak).sum(axis=1))


def evaluate_modes(scenes: Mapping[str, WindowBatch], predictors: Sequence[MultimodalPredictor],
                   n_modes: int, spread_mps: float = DEFAULT_MODE_SPREAD_MPS) -> dict[str, Any]:
    """Every multimodal predictor on every scene: ``{"modes", "spread_mps", "scenes": {scene:
    {predictor: scores}}, "average": {predictor: {min_ade, min_fde, nll}}}``."""
    results: dict[str, Any] = {"modes": n_modes, "spread_mps": spread_mps, "scenes": {},
                               "average": {}}
    for scene, windows in scenes.items():
        results["scenes"][scene] = {
            p.name: score_modes(p.predict_modes(windows, n_modes), windows, spread_mps).as_dict()
            for p in predictors}
    for p in predictors:
        rows = [results["scenes"][s][p.name] for s in scenes]
        if rows:
            results["average"][p.name] = {k: float(np.mean([r[k] for r in rows]))
                                          for k in ("min_ade", "min_fde", "nll")}
    return results


def format_modes_table(results: Mapping[str, Any], digits: int = 3) -> str:
    """minADE/minFDE, NLL and the largest calibration gap per scene and predictor, Markdown."""
    names = list(results["average"])
    m = results["modes"]
    lines = [f"minADE_{m}/minFDE_{m} [m], NLL [nats per position, σ_t = "
             f"{results['spread_mps']} m/s × t; stated: under the model's own covariances], "
             f"largest calibration gap (bins of ≥ {MIN_CALIBRATION_PAIRS} pairs)",
             "| scene | " + " | ".join(f"{n} min | {n} NLL | {n} gap" for n in names) + " |",
             "|---" * (3 * len(names) + 1) + "|"]
    for scene, row in results["scenes"].items():
        cells = [f"{row[n]['min_ade']:.{digits}f}/{row[n]['min_fde']:.{digits}f} | "
                 f"{row[n]['nll']:.2f}" + (f" (stated {row[n]['spread_nll']:.2f})"
                                           if row[n].get("spread_nll") is not None else "")
                 + f" | {row[n]['calibration_gap']:.2f}" for n in names]
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    avg = results["average"]
    lines.append("| average | " + " | ".join(
        f"{avg[n]['min_ade']:.{digits}f}/{avg[n]['min_fde']:.{digits}f} | {avg[n]['nll']:.2f} | "
        for n in names) + " |")
    return "\n".join(lines)


def format_calibration_table(results: Mapping[str, Any], predictor: str) -> str:
    """The reliability table of one predictor: per scene and bin, mean probability against
    how often the mode was best (pairs)."""
    lines = [f"calibration of {predictor}: mean probability / frequency of best (pairs)",
             "| scene | " + " | ".join(f"{b / 10:.1f}–{(b + 1) / 10:.1f}" for b in range(10))
             + " |", "|---" * 11 + "|"]
    for scene, row in results["scenes"].items():
        bins = {round(b["low"] * 10): b for b in row[predictor]["calibration"]}
        cells = [f"{bins[b]['probability']:.2f} / {bins[b]['frequency']:.2f} "
                 f"({bins[b]['pairs']})" if b in bins else "" for b in range(10)]
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def modes_path_for(model_path: Path) -> Path:
    """Where a model's mode calibration lives: ``models/sfmgnet.pt`` →
    ``models/sfmgnet.modes.json`` (``sfmgnet calibrate-modes`` writes it)."""
    return model_path.with_suffix(".modes.json")


def load_mode_calibration(path: Path) -> ModeCalibration:
    """Raises FileNotFoundError, or ValueError for a file that is not a calibration."""
    try:
        data = json.loads(path.read_text())
        return ModeCalibration.from_dict(data["mode_calibration"])
    except (KeyError, TypeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a mode calibration ({error})") from error
