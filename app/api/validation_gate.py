"""At most ``SARPLAN_VALIDATION_CONCURRENCY`` request bodies are validated at once in one API
process; the others wait for a slot, without holding a thread, up to
``SARPLAN_VALIDATION_WAIT_S``, then get a 503 with Retry-After.

Validating a mission, a study or a replan is CPU in a worker thread, bounded per request by
``SARPLAN_MAX_VALIDATION_WORK`` (about 1 s of CPU at most); it holds Python's GIL, so validations
running side by side take turns with the event loop and every other request of the process. A
status poll then waits for a turn behind each of them: ``bench/results/validation_cost.md``
measures another client's poll while 8 worst-case studies arrive at once, with one slot and with
as many as the requests. Waiting here costs no thread, so a queue of validations never takes the
thread pool from the reads.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ParamSpec, TypeVar

import anyio
from starlette.concurrency import run_in_threadpool

from app.services.errors import ServiceUnavailableError

P = ParamSpec("P")
T = TypeVar("T")


class ValidationBusyError(ServiceUnavailableError):
    """Every validation slot stayed taken for as long as a request may wait."""

    title = "Too many validations at once"


class ValidationGate:
    """The validation slots of one API process (made in its event loop, on startup)."""

    def __init__(self, slots: int, wait_s: float) -> None:
        self._limiter = anyio.CapacityLimiter(slots)
        self._wait_s = wait_s

    async def run(self, func: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> T:
        """``func(*args, **kwargs)`` in a worker thread once a slot is free."""
        acquired = False
        with anyio.move_on_after(self._wait_s):
            await self._limiter.acquire()
            acquired = True
        if not acquired:
            raise ValidationBusyError(
                f"{self._limiter.total_tokens:g} validation(s) already running here kept every slot "
                f"for {self._wait_s:g} s; nothing was stored, try again shortly"
            )
        try:
            return await run_in_threadpool(func, *args, **kwargs)
        finally:
            self._limiter.release()
