"""Sessions: snapshots in, predicted horizons out; a session's state; its live events (the
viewer's); forgetting it."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Response
from fastapi import Path as PathParam
from fastapi.responses import StreamingResponse

from service.api.deps import Owner, Service
from service.api.encoding import OrjsonRoute, json_body
from service.api.problems import problem_responses
from service.api.routes.examples import example
from service.core.errors import (
    REFUSALS_OF_SESSIONS,
    REFUSALS_OF_SNAPSHOTS,
    STREAMS_FULL,
    ServiceError,
)
from service.core.session_events import TooManyWatchersError
from service.schemas import PredictionResponse, SessionState, SnapshotRequest

SESSION_ID_PATTERN = r"^[A-Za-z0-9._~-]{1,64}$"
SessionId = Annotated[str, PathParam(pattern=SESSION_ID_PATTERN,
                                     description="1-64 of A-Z a-z 0-9 . _ ~ -")]

router = APIRouter(prefix="/v1/sessions", tags=["sessions"], route_class=OrjsonRoute)


@router.post("/{session_id}/snapshots", response_model=PredictionResponse,
             summary="Send one scene snapshot; get every agent's predicted horizon",
             responses=problem_responses(*REFUSALS_OF_SNAPSHOTS))
async def post_snapshot(session_id: SessionId, service: Service, owner: Owner,
                        body: Annotated[SnapshotRequest, Body(openapi_examples={
                            "eth": {"summary": "a real ETH scene (frame 4769)",
                                    "value": example("eth_snapshot.json")}})]) -> Response:
    return json_body(await service.snapshot(owner, session_id, body))


@router.get("/{session_id}", response_model=SessionState,
            summary="Tracks, last timestamp and goal hypotheses",
            responses=problem_responses(*REFUSALS_OF_SESSIONS))
async def get_session(session_id: SessionId, service: Service, owner: Owner) -> SessionState:
    return await service.session_state(owner, session_id)


@router.delete("/{session_id}", status_code=204, summary="Forget a session",
               responses=problem_responses(*REFUSALS_OF_SESSIONS))
async def delete_session(session_id: SessionId, service: Service, owner: Owner) -> Response:
    await service.delete(owner, session_id)
    return Response(status_code=204)


@router.get("/{session_id}/events", summary="The session's snapshots as they are applied "
            "(server-sent events, for the viewer)",
            response_class=StreamingResponse,
            responses={200: {"content": {"text/event-stream": {"schema": {"type": "string"}}},
                             "description": "one `snapshot` event per applied snapshot: "
                             "`observed` positions, `groups`, the session's `obstacles`, "
                             "`plans` and the `prediction` answered"},
                       **problem_responses(*REFUSALS_OF_SESSIONS, STREAMS_FULL)})
async def session_events(session_id: SessionId, service: Service, owner: Owner
                         ) -> StreamingResponse:
    try:
        events = service.events.stream(owner, session_id)
    except TooManyWatchersError as error:
        raise ServiceError(STREAMS_FULL, str(error)) from error
    return StreamingResponse(events, media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
