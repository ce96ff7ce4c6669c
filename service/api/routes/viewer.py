"""The viewer: a page that draws one session live (served by the app itself, no CDN: robots
are often offline). The page is static; everything it draws comes from the session's events
(``GET /v1/sessions/{id}/events``), which need the same key as any ``/v1`` route, so with auth
on the page shows nothing until it is given a key."""

from __future__ import annotations

from functools import cache
from importlib import resources

from fastapi import APIRouter, Response

from service.api.routes.sessions import SessionId

router = APIRouter(prefix="/viewer", tags=["viewer"], include_in_schema=False)


@cache
def asset(name: str) -> bytes:
    """A file of the viewer (package data: service/viewer)."""
    return resources.files("service").joinpath("viewer", name).read_bytes()


@router.get("")
async def viewer_page() -> Response:
    return Response(asset("index.html"), media_type="text/html; charset=utf-8")


@router.get("/sessions/{session_id}")
async def viewer_session_page(session_id: SessionId) -> Response:
    return Response(asset("index.html"), media_type="text/html; charset=utf-8")


@router.get("/viewer.js")
async def viewer_script() -> Response:
    return Response(asset("viewer.js"), media_type="text/javascript; charset=utf-8",
                    headers={"Cache-Control": "no-cache"})
