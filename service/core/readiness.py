"""Whether the service can answer, told the same way to REST's ``/readyz`` and to gRPC health:
its model loaded and warmed up, and its session store answering. (``/healthz`` is liveness:
the process is up, whatever the store does.)

The store is pinged every ``CHECK_S`` by a task the app runs (:meth:`Readiness.watch`), and
a session call that finds it down marks it down at once; only a ping that answers brings it
back. Whoever must follow the state (gRPC health) subscribes with :meth:`on_change`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable

from service.core.sessions import SessionStore

logger = logging.getLogger(__name__)

#: Between two pings of the store [s].
CHECK_S = 1.0
#: A ping not answered within this is a store down [s].
PING_TIMEOUT_S = 1.0

Listener = Callable[[bool], Awaitable[None]]


class Readiness:
    """The service's readiness (see the module docstring).

    Args:
        store: the session store; model_ready: whether the engine is loaded and warmed up.
    """

    def __init__(self, store: SessionStore, model_ready: Callable[[], bool]) -> None:
        self.store, self.model_ready = store, model_ready
        self.store_answers = True
        self._listeners: list[Listener] = []
        self._told: bool | None = None
        self._telling: set[asyncio.Task[None]] = set()

    def state(self) -> tuple[bool, str]:
        """(ready, why not)."""
        if not self.model_ready():
            return False, "the model is not loaded and warmed up yet"
        if not self.store_answers:
            return False, "the session store does not answer"
        return True, ""

    @property
    def ready(self) -> bool:
        return self.state()[0]

    def on_change(self, listener: Listener) -> None:
        """Call ``listener(ready)`` now (from :meth:`tell`) and whenever readiness changes."""
        self._listeners.append(listener)
        self._told = None

    def store_down(self) -> None:
        """A session call found the store down: not ready until a ping answers (the
        listeners are told now, from the running event loop)."""
        if not self.store_answers:
            return
        logger.warning("the session store does not answer: not ready")
        self.store_answers = False
        with contextlib.suppress(RuntimeError):  # no running loop: the next check tells
            task = asyncio.get_running_loop().create_task(self.tell())
            self._telling.add(task)
            task.add_done_callback(self._telling.discard)

    async def check(self) -> bool:
        """Ping the store once; returns readiness, listeners told if it changed."""
        try:
            answers = await asyncio.wait_for(self.store.ping(), PING_TIMEOUT_S)
        except (TimeoutError, OSError):
            answers = False
        if answers and not self.store_answers:
            logger.info("the session store answers again")
        elif not answers and self.store_answers:
            logger.warning("the session store does not answer: not ready")
        self.store_answers = answers
        await self.tell()
        return self.ready

    async def tell(self) -> None:
        """Tell the listeners the readiness, if it changed since they were last told."""
        ready = self.ready
        if ready != self._told:
            self._told = ready
            for listener in self._listeners:
                await listener(ready)

    async def watch(self) -> None:
        """Check every ``CHECK_S`` until cancelled."""
        while True:
            try:
                await self.check()
            except Exception:  # a listener's failure: logged, never the end of the watch
                logger.exception("readiness check failed")
            await asyncio.sleep(CHECK_S)
