"""The limits on every size of a request that drives its cost, checked before any work: agents
per scene, history points per agent, destinations and obstacles per scene, and the work
budget of the whole request. Each refusal names the field, the count and the limit with its
setting (service/core/settings.py); ``GET /v1/model`` lists them (:meth:`Limits.as_json`).

The work of a scene is what the engine rolls out for it: each agent once, once more per mode
(``modes`` > 1) and once more per candidate plan; a request's is the sum over its scenes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from service.core.errors import OVER_WORK_BUDGET, FieldError, ServiceError, over_limit
from service.schemas import PredictRequest, SceneFields, SnapshotRequest


def scene_work(body: SceneFields, n_agents: int) -> int:
    """Agent-futures the engine rolls out for one scene of ``n_agents``: each agent's own,
    each of its ``modes`` (when more than one) and one under each candidate plan."""
    futures = 1 + (body.modes if body.modes > 1 else 0) + len(body.candidates)
    return n_agents * futures


@dataclass(frozen=True)
class Limits:
    """What one request may ask for (the settings of the same names)."""

    max_agents: int
    max_history_points: int
    max_destinations: int
    max_obstacles: int
    max_request_work: int

    @classmethod
    def of(cls, settings: Any) -> Limits:
        return cls(**{name: getattr(settings, name) for name in cls.__dataclass_fields__})

    def as_json(self) -> dict[str, int]:
        return asdict(self)

    def check_snapshot(self, body: SnapshotRequest) -> int:
        """Refuse a snapshot over a limit (ServiceError, LIMIT_EXCEEDED or OVER_WORK_BUDGET);
        returns its work."""
        self.check_scene(body, len(body.agents), "")
        work = scene_work(body, len(body.agents))
        self.check_work(work, "body")
        return work

    def check_stateless(self, bodies: Sequence[PredictRequest],
                        prefix_of: Callable[[int], str], field: str) -> int:
        """Refuse stateless scenes over a limit; ``prefix_of(i)`` is scene i's field prefix
        ("" for /v1/predict, "scenes[i]." for a batch), ``field`` the whole request's.
        Returns their work."""
        work = 0
        for s, body in enumerate(bodies):
            prefix = prefix_of(s)
            self.check_scene(body, len(body.agents), prefix)
            for i, agent in enumerate(body.agents):
                if len(agent.history) > self.max_history_points:
                    raise over_limit(f"{prefix}agents[{i}].history", len(agent.history),
                                     "points", self.max_history_points, "max_history_points")
            work += scene_work(body, len(body.agents))
        self.check_work(work, field)
        return work

    def check_scene(self, body: SceneFields, n_agents: int, prefix: str) -> None:
        if n_agents > self.max_agents:
            raise over_limit(f"{prefix}agents", n_agents, "agents", self.max_agents,
                             "max_agents")
        if len(body.destinations) > self.max_destinations:
            raise over_limit(f"{prefix}destinations", len(body.destinations), "destinations",
                             self.max_destinations, "max_destinations")
        if body.obstacles is not None:
            count = len(body.obstacles.segments) + len(body.obstacles.circles)
            if count > self.max_obstacles:
                raise over_limit(f"{prefix}obstacles", count, "segments and circles",
                                 self.max_obstacles, "max_obstacles")

    def check_work(self, work: int, field: str) -> None:
        if work > self.max_request_work:
            reason = (f"{work} agent-futures (agents × (1 + modes + candidates), summed over "
                      f"the scenes), the limit is {self.max_request_work} (max_request_work)")
            raise ServiceError(OVER_WORK_BUDGET, f"{field}: {reason}",
                               [FieldError(field, reason)])
