"""Waiting out a database outage instead of turning it into a failed mission."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TypeVar

from app.db.engine import is_unavailable
from app.services.errors import DatabaseUnavailableError

log = logging.getLogger(__name__)

T = TypeVar("T")

_FIRST_WAIT_S = 0.5
_MAX_WAIT_S = 5.0


def with_db_retry(
    step: Callable[[], T],
    *,
    what: str,
    patience_s: float,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], object] = time.sleep,
) -> T:
    """Run ``step`` (one transaction) until the database answers, for at most ``patience_s``.

    Waits 0.5 s, then twice as long each time up to 5 s, between tries. Errors that are not an
    outage (see :func:`app.db.engine.is_unavailable`) propagate at once; an outage longer than
    ``patience_s`` raises :class:`DatabaseUnavailableError`.
    """
    deadline = clock() + patience_s
    wait = _FIRST_WAIT_S
    tries = 0
    while True:
        try:
            return step()
        except Exception as exc:
            if not is_unavailable(exc):
                raise
            tries += 1
            if tries == 1:
                log.warning("database unavailable while %s (%s); waiting it out", what, type(exc).__name__)
            if clock() + wait > deadline:
                raise DatabaseUnavailableError(
                    f"the database was unreachable for {patience_s:g} s while {what}"
                ) from exc
        sleep(wait)
        wait = min(wait * 2, _MAX_WAIT_S)
