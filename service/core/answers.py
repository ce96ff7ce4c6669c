"""What the data plane answers, typed: each class is one response model of service/schemas.py
field for field and in its order (a test holds them equal), with the engine's arrays inside as
numpy (trajectories (h, 2) [m], forces (h, 2) [m/s²] per force), never copied into Python
floats. REST writes them as JSON (:func:`answer_json`, orjson straight from the arrays), gRPC
converts them to messages (service/grpc/convert.py)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import orjson

Status = Literal["predicted", "warming_up", "planned"]


@dataclass(frozen=True, slots=True)
class ModelIdentity:
    """Which graph answered (:class:`~service.schemas.ModelInfo`)."""

    name: str
    version: str
    sha256: str


@dataclass(frozen=True, slots=True)
class GoalAnswer:
    """A track's IMM goal estimate (:class:`~service.schemas.GoalOut`): position [m], unit
    direction e_α, probability μ."""

    position: tuple[float, float]
    direction: tuple[float, float]
    probability: float


@dataclass(frozen=True, slots=True)
class ModeAnswer:
    """One of an agent's futures (:class:`~service.schemas.ModeOut`): covariance (h, 3)
    σxx, σxy, σyy [m²] per position, or None where the model states no spread."""

    probability: float
    trajectory: np.ndarray
    covariance: np.ndarray | None
    forces: dict[str, np.ndarray]


@dataclass(frozen=True, slots=True)
class AgentAnswer:
    """One agent (:class:`~service.schemas.AgentPrediction`)."""

    id: str
    status: Status
    needs: str | None = None
    trajectory: np.ndarray | None = None
    covariance: np.ndarray | None = None
    forces: dict[str, np.ndarray] | None = None
    goal: GoalAnswer | None = None
    modes: tuple[ModeAnswer, ...] | None = None
    mode_remainder: float | None = None
    ade_m: float | None = None
    fde_m: float | None = None
    min_ade_m: float | None = None
    min_fde_m: float | None = None


@dataclass(frozen=True, slots=True)
class CandidateAnswer:
    """Everyone's futures under one candidate plan (:class:`~service.schemas.CandidateOut`)."""

    agents: tuple[AgentAnswer, ...]
    min_distance_m: float | None
    closest_agent: str | None
    closest_step: int | None
    first_step_within_clearance: int | None


@dataclass(frozen=True, slots=True)
class NoiseAnswer:
    """The velocity filter's noise statistic (:class:`~service.schemas.VelocityNoiseOut`):
    the ratio λ it used, and the earlier snapshots of the session it pooled."""

    ratio: float
    history_snapshots: int


@dataclass(frozen=True, slots=True)
class PredictionAnswer:
    """One scene's answer (:class:`~service.schemas.PredictionResponse`)."""

    session_id: str | None
    timestamp: float
    step_s: float
    frame_id: str | None
    model: ModelIdentity
    agents: tuple[AgentAnswer, ...]
    candidates: tuple[CandidateAnswer, ...] | None = None
    velocity_noise: NoiseAnswer | None = None


@dataclass(frozen=True, slots=True)
class BatchMetricsAnswer:
    """Means over scored agents (:class:`~service.schemas.BatchMetrics`)."""

    ade: float | None
    fde: float | None
    agents: int
    min_ade: float | None = None
    min_fde: float | None = None


@dataclass(frozen=True, slots=True)
class BatchAnswer:
    """``/v1/batch``'s answer (:class:`~service.schemas.BatchResponse`)."""

    results: tuple[PredictionAnswer, ...]
    metrics: BatchMetricsAnswer
    scene_metrics: tuple[BatchMetricsAnswer, ...]


def answer_size(answer: PredictionAnswer | BatchAnswer) -> int:
    """Agent-futures in an answer (each agent's own, its modes, its candidates'): what writing
    it costs."""
    if isinstance(answer, BatchAnswer):
        return sum(answer_size(result) for result in answer.results)
    own = sum(1 + len(agent.modes or ()) for agent in answer.agents)
    return own + sum(len(candidate.agents) for candidate in answer.candidates or ())


#: Items of a long list written per orjson call: each call holds the GIL, so a large answer
#: is written in parts with Python between them, where the event loop's thread can run.
ITEMS_PER_CALL = 32
_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def answer_json(answer: Any) -> bytes:
    """An answer (or any part of one) as JSON, numpy arrays written by orjson from their
    buffers. A large one is written in parts of at most ``ITEMS_PER_CALL`` agents (a
    16,000-agent batch is about 50 MB of JSON, a quarter of a second in one call)."""
    return b"".join(_parts(answer))


def _parts(value: Any) -> list[bytes]:
    if isinstance(value, BatchAnswer) or (
            isinstance(value, PredictionAnswer | CandidateAnswer) and _large(value)):
        parts = [b"{"]
        for i, name in enumerate(value.__slots__):
            parts += [b"," if i else b"", orjson.dumps(name), b":",
                      *_parts(getattr(value, name))]
        return [*parts, b"}"]
    if isinstance(value, tuple) and value and isinstance(value[0], PredictionAnswer
                                                         | CandidateAnswer):
        parts = [b"["]
        for i, item in enumerate(value):
            parts += [b"," if i else b"", *_parts(item)]
        return [*parts, b"]"]
    if isinstance(value, tuple) and len(value) > ITEMS_PER_CALL:
        parts = [b"["]
        for start in range(0, len(value), ITEMS_PER_CALL):
            chunk = orjson.dumps(value[start:start + ITEMS_PER_CALL], option=_OPTIONS)
            parts += [b"," if start else b"", chunk[1:-1]]
        return [*parts, b"]"]
    return [orjson.dumps(value, option=_OPTIONS)]


def _large(value: PredictionAnswer | CandidateAnswer) -> bool:
    """Whether a scene's answer is written in parts: many agents, or candidates."""
    return len(value.agents) > ITEMS_PER_CALL or bool(getattr(value, "candidates", None))
