"""One session of a running service, the same to the replay over either transport: ``send``
a snapshot (REST shape), get the REST client's ``PredictionResponse``.

A refused snapshot (one the session cannot take, the replay goes on past it) raises
:class:`SnapshotRefusedError`; a service that cannot be used at all (unreachable, the key
refused, overloaded) raises :class:`ServiceError`, whose message starts with the parameter
at fault (``url:``, ``grpc:``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any, Protocol

import grpc
import httpx

from clients.grpc_client import GrpcPredictorClient, StreamSnapshotRefusedError, prediction_response
from clients.http_client import SFMGNetAPIError, SFMGNetClient
from service.schemas import PredictionResponse

#: HTTP statuses and gRPC codes of a refused snapshot: 409 (does not follow the session),
#: 422 (a field's value, or more people than the service takes).
REFUSED_STATUSES = (409, 422)
REFUSED_CODES = (grpc.StatusCode.FAILED_PRECONDITION, grpc.StatusCode.INVALID_ARGUMENT,
                 grpc.StatusCode.RESOURCE_EXHAUSTED)
#: Per snapshot [s]: far beyond any answer, short of a hung replay.
TIMEOUT_S = 30.0


class SnapshotRefusedError(Exception):
    """The service refused one snapshot; the message is the service's reason."""


class ServiceError(RuntimeError):
    """The service cannot be used (see the module docstring)."""


class SessionSender(Protocol):
    """One session of a running service, over some transport."""

    def send(self, body: dict[str, Any]) -> PredictionResponse: ...


class HttpSession:
    """A session over HTTP (:class:`clients.http_client.SFMGNetClient`)."""

    def __init__(self, client: SFMGNetClient, session_id: str, url: str) -> None:
        self.client, self.session_id, self.url = client, session_id, url

    def send(self, body: dict[str, Any]) -> PredictionResponse:
        try:
            return self.client.snapshot(self.session_id, body)
        except SFMGNetAPIError as error:
            fields = [e.get("field") for e in error.problem.get("errors", [])]
            if "session_id" in fields:  # the same for every snapshot: no replay
                raise ServiceError(error.problem.get("detail") or str(error)) from None
            if error.status in REFUSED_STATUSES:  # the detail, as gRPC gives it
                detail = error.problem.get("detail") or str(error)
                raise SnapshotRefusedError(f"{error.status}: {detail}") from None
            raise ServiceError(f"url: {self.url} refused: {error}") from None
        except httpx.TransportError as error:
            raise ServiceError(f"url: {self.url}: {error}") from None

    def close(self) -> None:
        """Delete the session (nothing if it was never created)."""
        try:
            self.client.delete_session(self.session_id)
        except SFMGNetAPIError as error:
            if error.status != 404:
                raise ServiceError(f"url: {self.url} refused: {error}") from None
        except httpx.TransportError as error:
            raise ServiceError(f"url: {self.url}: {error}") from None


class GrpcSession:
    """A session over gRPC's ``StreamSession``, one snapshot at a time."""

    def __init__(self, client: GrpcPredictorClient, session_id: str, target: str) -> None:
        self.client, self.session_id, self.target = client, session_id, target
        self.stream = client.session_stream(session_id)

    def send(self, body: dict[str, Any]) -> PredictionResponse:
        try:
            return prediction_response(self.stream.snapshot(body))
        except StreamSnapshotRefusedError as refused:  # the stream goes on
            problem = refused.problem
            if problem.status in REFUSED_STATUSES:
                raise SnapshotRefusedError(f"{problem.status}: {problem.detail}") from None
            raise ServiceError(f"grpc: {self.target}: {problem.status} {problem.title}: "
                               f"{problem.detail}") from None
        except grpc.RpcError as error:
            if error.code() in REFUSED_CODES:
                raise SnapshotRefusedError(f"{error.code().name}: {error.details()}") from None
            raise ServiceError(f"grpc: {self.target}: {error.code().name}: "
                               f"{error.details()}") from None

    def close(self) -> None:
        """End the stream and delete the session (nothing if it was never created)."""
        try:
            self.stream.close()
            self.client.delete_session(self.session_id)
        except grpc.RpcError as error:
            if error.code() != grpc.StatusCode.NOT_FOUND:
                raise ServiceError(f"grpc: {self.target}: {error.code().name}: "
                                   f"{error.details()}") from None


@contextlib.contextmanager
def open_session(session_id: str, url: str, grpc_target: str | None = None,
                 api_key: str | None = None) -> Iterator[SessionSender]:
    """The session ``session_id`` over gRPC at ``grpc_target`` if given, else HTTP at
    ``url``; deleted on the way out (a failure to delete it after another failure is not
    said)."""
    session: HttpSession | GrpcSession
    with contextlib.ExitStack() as clients:
        if grpc_target is not None:
            session = GrpcSession(clients.enter_context(GrpcPredictorClient(
                grpc_target, api_key=api_key, timeout_s=TIMEOUT_S)), session_id, grpc_target)
        else:
            session = HttpSession(clients.enter_context(SFMGNetClient(
                url, api_key=api_key, timeout_s=TIMEOUT_S)), session_id, url)
        try:
            yield session
        except BaseException:
            with contextlib.suppress(ServiceError):  # the first failure is the one to say
                session.close()
            raise
        session.close()
