"""What the routes are given (FastAPI dependencies): the data plane and the caller."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.core.auth import ApiKeys
from service.core.dataplane import DataPlane

# Both are ``async def`` although they await nothing: FastAPI runs a plain ``def`` dependency
# in its thread pool, two thread hops per request (0.4 ms of a 20-agent snapshot, measured).


async def data_plane(request: Request) -> DataPlane:
    return request.app.state.service


async def caller(request: Request) -> str:
    """The caller's owner identity (service/core/auth.py); 401 without a valid key."""
    keys: ApiKeys = request.app.state.api_keys
    return keys.owner(request.headers.get("authorization"))


Service = Annotated[DataPlane, Depends(data_plane)]
Owner = Annotated[str, Depends(caller)]
#: For routes that check the key but keep nothing per owner.
AUTHORIZED = [Depends(caller)]
