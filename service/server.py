"""Running the app under uvicorn: one process, or several workers on a shared store."""

from __future__ import annotations

import logging
import os
from typing import Any

from service.core.settings import Settings

logger = logging.getLogger("service")


def uvicorn_options(host: str, port: int) -> dict[str, Any]:
    """How the service runs uvicorn (``sfmgnet serve`` and the service benchmark).

    Idle keep-alive connections are kept 75 s (nginx's default), longer than clients' pools
    keep them (httpx: 5 s): with uvicorn's 5 s the two timers race, and a client reusing a
    connection the server is closing gets a ReadError (kserve/kserve#5446)."""
    return {"host": host, "port": port, "log_level": "info", "timeout_graceful_shutdown": 10,
            "timeout_keep_alive": 75}


def run(settings: Settings) -> None:
    """Serve until interrupted. With several workers each builds its app from the
    environment, which these settings are written into first (none pins a CPU)."""
    import uvicorn

    from service.api.app import create_app

    if settings.api_keys:
        logger.info("bearer auth on for /v1 (%d key%s)", len(settings.api_keys),
                    "s" * (len(settings.api_keys) > 1))
    options = uvicorn_options(settings.host, settings.port)
    if settings.workers > 1:
        os.environ.update(settings.environment())
        uvicorn.run("service.api.app:app_from_env", factory=True, workers=settings.workers,
                    **options)
        return
    uvicorn.run(create_app(settings), **options)
