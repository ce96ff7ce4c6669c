"""What a session id and a snapshot must satisfy, and what a session reports of itself
(``GET /v1/sessions/{id}``): the rules both transports apply through the data plane."""

from __future__ import annotations

import re

import numpy as np

from service.core.errors import (
    DESTINATIONS_CHANGED,
    FRAME_MISMATCH,
    STALE_SNAPSHOT,
    invalid,
    refused,
)
from service.core.scenes_out import goals_out
from service.core.sessions import Session
from service.schemas import (
    MAX_SPEED_MPS,
    GoalOut,
    NoiseBinOut,
    SessionState,
    SnapshotRequest,
    TrackState,
)

#: A session id: what REST's path takes (its pattern is this one) and gRPC checks the same.
SESSION_ID_PATTERN = r"^[A-Za-z0-9._~-]{1,64}$"
SESSION_ID_RULE = "1-64 of A-Z a-z 0-9 . _ ~ -"
_SESSION_ID = re.compile(SESSION_ID_PATTERN)


def check_session_id(session_id: str) -> str:
    """``session_id`` if it is one.

    Raises:
        ServiceError: INVALID_REQUEST naming the field ``session_id``.
    """
    if not _SESSION_ID.fullmatch(session_id):
        shown = session_id if len(session_id) <= 80 else session_id[:80] + "…"
        raise invalid("session_id", f"{shown!r} is not {SESSION_ID_RULE}")
    return session_id


def session_state(session: Session) -> SessionState:
    """What ``GET /v1/sessions/{id}`` reports of a session."""
    ids = list(session.histories)
    noise = [NoiseBinOut(start_s=start_s, lag0_m2=lag0, lag1_m2=lag1)
             for start_s, lag0, lag1 in session.noise_history.timed_bins()]
    if not ids:
        return SessionState(session_id=session.session_id, frame_id=session.frame_id,
                            last_timestamp=session.last_timestamp, snapshots=session.snapshots,
                            tracks=[], noise_history=noise)
    estimate = session.tracker.estimate(ids)
    goals = goals_out(estimate, len(ids))
    tracks = []
    for row, (agent_id, goal) in enumerate(zip(ids, goals, strict=True)):
        history = session.histories[agent_id]
        tracks.append(TrackState(
            id=agent_id, observations=len(history), last_seen=history[-1][0],
            goal=None if goal is None else GoalOut(position=goal.position,
                                                   direction=goal.direction,
                                                   probability=goal.probability),
            hypotheses=[tuple(h) for h in estimate.hypotheses[row].tolist()],
            probabilities=estimate.mode_probabilities[row].tolist()))
    return SessionState(session_id=session.session_id, frame_id=session.frame_id,
                        last_timestamp=session.last_timestamp, snapshots=session.snapshots,
                        tracks=tracks, noise_history=noise)


def refusal(session: Session, body: SnapshotRequest) -> tuple[list[str], np.ndarray]:
    """Check ``body`` against the session's state, changing nothing: its agent ids and
    positions, or a ServiceError (a 409 kind for a snapshot that does not follow the session,
    INVALID_REQUEST for a jump faster than ``MAX_SPEED_MPS``)."""
    if body.frame_id != session.frame_id:
        raise refused(FRAME_MISMATCH, "frame_id", "differs from the session's",
                      f"frame_id {body.frame_id!r}: this session is in frame "
                      f"{session.frame_id!r}")
    if session.last_timestamp is not None and not body.timestamp > session.last_timestamp:
        raise refused(STALE_SNAPSHOT, "timestamp", "not after the last",
                      f"timestamp {body.timestamp} is not after the session's last "
                      f"{session.last_timestamp}")
    if body.destinations and tuple(map(tuple, body.destinations)) != session.destinations:
        raise refused(DESTINATIONS_CHANGED, "destinations", "differ from the session's",
                      DESTINATIONS_CHANGED.example)
    ids = [a.id for a in body.agents]
    positions = np.array([a.position for a in body.agents], dtype=np.float64)
    for i, agent_id in enumerate(ids):
        if agent_id in session.histories:
            t0, x0, y0 = session.histories[agent_id][-1]
            speed = float(np.hypot(positions[i, 0] - x0, positions[i, 1] - y0)) / (
                body.timestamp - t0)
            if speed > MAX_SPEED_MPS:
                raise invalid(f"agents[{i}].position", f"{speed:.3g} m/s since agent "
                              f"{agent_id!r} was last seen, more than {MAX_SPEED_MPS} m/s")
    return ids, positions

