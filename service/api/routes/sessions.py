"""Sessions: snapshots in, predicted horizons out; a session's state; its live events (the
viewer's); forgetting it."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Response
from fastapi import Path as PathParam
from fastapi.responses import StreamingResponse

from service.api.deps import Owner, Service
from service.api.encoding import OrjsonRoute
from service.api.problems import problem_responses
from service.api.routes.examples import example
from service.core.errors import (
    REFUSALS_OF_SESSIONS,
    REFUSALS_OF_SNAPSHOTS,
    STREAMS_FULL,
    TOO_MANY_STREAMS,
)
from service.core.session_rules import SESSION_ID_PATTERN, SESSION_ID_RULE
from service.schemas import PredictionResponse, SessionState, SnapshotRequest

SessionId = Annotated[str, PathParam(pattern=SESSION_ID_PATTERN, description=SESSION_ID_RULE)]

router = APIRouter(prefix="/v1/sessions", tags=["sessions"], route_class=OrjsonRoute)


@router.post("/{session_id}/snapshots", response_model=PredictionResponse,
             operation_id="post_snapshot",
             summary="Send one scene snapshot; get every agent's predicted horizon",
             responses=problem_responses(*REFUSALS_OF_SNAPSHOTS))
async def post_snapshot(session_id: SessionId, service: Service, owner: Owner,
                        body: Annotated[SnapshotRequest, Body(openapi_examples={
                            "eth": {"summary": "a real ETH scene (frame 4769)",
                                    "value": example("eth_snapshot.json")}})]) -> Response:
    answer = await service.snapshot(owner, session_id, body)
    return Response(answer.json, media_type="application/json")


@router.get("/{session_id}", response_model=SessionState, operation_id="get_session",
            summary="Tracks, last timestamp and goal hypotheses",
            responses=problem_responses(*REFUSALS_OF_SESSIONS))
async def get_session(session_id: SessionId, service: Service, owner: Owner) -> SessionState:
    return await service.session_state(owner, session_id)


@router.delete("/{session_id}", status_code=204, operation_id="delete_session",
               summary="Forget a session (its event streams end)",
               responses=problem_responses(*REFUSALS_OF_SESSIONS))
async def delete_session(session_id: SessionId, service: Service, owner: Owner) -> Response:
    await service.delete(owner, session_id)
    return Response(status_code=204)


@router.get("/{session_id}/events", operation_id="session_events",
            summary="The session's snapshots as they are applied (server-sent events, for the "
            "viewer)", response_class=StreamingResponse,
            responses={200: {"content": {"text/event-stream": {"schema": {"type": "string"}}},
                             "description": "first the session's recent `snapshot` events (up "
                             "to 60), then one per applied snapshot: `observed` positions, "
                             "`groups`, the session's `obstacles`, `plans` and the "
                             "`prediction` answered; a `closed` event (`reason`: deleted, "
                             "expired, restarted) ends it"},
                       **problem_responses(*REFUSALS_OF_SESSIONS, TOO_MANY_STREAMS,
                                           STREAMS_FULL)})
async def session_events(session_id: SessionId, service: Service, owner: Owner
                         ) -> StreamingResponse:
    events = await service.session_events(owner, session_id)
    return StreamingResponse(events, media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
