"""Typed Python clients of the SFMGNet REST API, sync and async, over httpx.

Timeouts on every call; connection failures (the request never reached the server) are retried
with exponential backoff; any 4xx/5xx raises :class:`SFMGNetAPIError` carrying the server's
problem+json. Responses are the service's own pydantic models.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any
from urllib.parse import quote

import httpx

from service.schemas import BatchResponse, PredictionResponse, SessionState

#: Failures after which a request certainly did not reach the server, so retrying is safe.
_RETRYABLE = (httpx.ConnectError, httpx.ConnectTimeout)


class SFMGNetAPIError(Exception):
    """A 4xx/5xx answer. ``status`` is the HTTP status, ``problem`` the RFC 9457 body."""

    def __init__(self, status: int, problem: dict[str, Any]) -> None:
        self.status, self.problem = status, problem
        fields = "; ".join(f"{e.get('field')}: {e.get('reason')}"
                           for e in problem.get("errors", []))
        super().__init__(f"{status} {problem.get('title', '')}: "
                         f"{fields or problem.get('detail', '')}")


def _raise_for_problem(response: httpx.Response) -> None:
    if response.status_code < 400:
        return
    try:
        problem = response.json()
    except ValueError:
        problem = {"title": response.reason_phrase, "detail": response.text[:500]}
    raise SFMGNetAPIError(response.status_code, problem)


def _session_path(session_id: str) -> str:
    """The session's URL path, its id percent-encoded: an id with a '/' or a '?' reaches the
    server as that id (and is refused naming ``session_id``), not as another route."""
    return f"/v1/sessions/{quote(session_id, safe='')}"


def _headers(api_key: str | None) -> dict[str, str]:
    return {"Authorization": f"Bearer {api_key}"} if api_key else {}


class SFMGNetClient:
    """Blocking client.

    Args:
        base_url: e.g. ``http://127.0.0.1:8000``; api_key: bearer token if the server wants one.
        timeout_s: per request; retries: extra tries on connection errors; backoff_s: first
            pause, doubled each retry.
    """

    def __init__(self, base_url: str, api_key: str | None = None, timeout_s: float = 10.0,
                 retries: int = 3, backoff_s: float = 0.2,
                 transport: httpx.BaseTransport | None = None) -> None:
        self.retries, self.backoff_s = retries, backoff_s
        self._http = httpx.Client(base_url=base_url, timeout=timeout_s,
                                  headers=_headers(api_key), transport=transport)

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> SFMGNetClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _request(self, method: str, path: str, json: Any = None) -> httpx.Response:
        pause = self.backoff_s
        for attempt in range(self.retries + 1):
            try:
                response = self._http.request(method, path, json=json)
                break
            except _RETRYABLE:
                if attempt == self.retries:
                    raise
                time.sleep(pause)
                pause *= 2
        _raise_for_problem(response)
        return response

    def snapshot(self, session_id: str, snapshot: dict[str, Any]) -> PredictionResponse:
        response = self._request("POST", f"{_session_path(session_id)}/snapshots", snapshot)
        return PredictionResponse.model_validate(response.json())

    def session(self, session_id: str) -> SessionState:
        return SessionState.model_validate(self._request(
            "GET", _session_path(session_id)).json())

    def delete_session(self, session_id: str) -> None:
        self._request("DELETE", _session_path(session_id))

    def predict(self, body: dict[str, Any]) -> PredictionResponse:
        return PredictionResponse.model_validate(self._request("POST", "/v1/predict",
                                                               body).json())

    def batch(self, scenes: list[dict[str, Any]]) -> BatchResponse:
        return BatchResponse.model_validate(self._request("POST", "/v1/batch",
                                                          {"scenes": scenes}).json())

    def model(self) -> dict[str, Any]:
        return self._request("GET", "/v1/model").json()

    def ready(self) -> bool:
        try:
            return self._http.get("/readyz").status_code == 200
        except httpx.TransportError:
            return False


class AsyncSFMGNetClient:
    """The same API for asyncio code (one ``httpx.AsyncClient``)."""

    def __init__(self, base_url: str, api_key: str | None = None, timeout_s: float = 10.0,
                 retries: int = 3, backoff_s: float = 0.2,
                 transport: httpx.AsyncBaseTransport | None = None) -> None:
        self.retries, self.backoff_s = retries, backoff_s
        self._http = httpx.AsyncClient(base_url=base_url, timeout=timeout_s,
                                       headers=_headers(api_key), transport=transport)

    async def aclose(self) -> None:
        await self._http.aclose()

    async def __aenter__(self) -> AsyncSFMGNetClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def _request(self, method: str, path: str, json: Any = None) -> httpx.Response:
        pause = self.backoff_s
        for attempt in range(self.retries + 1):
            try:
                response = await self._http.request(method, path, json=json)
                break
            except _RETRYABLE:
                if attempt == self.retries:
                    raise
                await asyncio.sleep(pause)
                pause *= 2
        _raise_for_problem(response)
        return response

    async def snapshot(self, session_id: str, snapshot: dict[str, Any]) -> PredictionResponse:
        response = await self._request("POST", f"{_session_path(session_id)}/snapshots",
                                       snapshot)
        return PredictionResponse.model_validate(response.json())

    async def session(self, session_id: str) -> SessionState:
        response = await self._request("GET", _session_path(session_id))
        return SessionState.model_validate(response.json())

    async def delete_session(self, session_id: str) -> None:
        await self._request("DELETE", _session_path(session_id))

    async def predict(self, body: dict[str, Any]) -> PredictionResponse:
        response = await self._request("POST", "/v1/predict", body)
        return PredictionResponse.model_validate(response.json())

    async def batch(self, scenes: list[dict[str, Any]]) -> BatchResponse:
        response = await self._request("POST", "/v1/batch", {"scenes": scenes})
        return BatchResponse.model_validate(response.json())

    async def model(self) -> dict[str, Any]:
        return (await self._request("GET", "/v1/model")).json()
