"""Failed authentications per client address: a limit in front of the key lookup, and their log.

A request presenting a made-up key costs a database lookup (its prefix is looked up). So every
client address may fail at most ``limit`` times in a minute window (the fixed windows of
:mod:`app.services.ratelimit`, shared through Redis with a broker): after that, every request
of that address that presents a key is a 429 until the window ends, before the key is looked at
(a valid key included: its check would cost the same lookup, and the address is the only thing
that tells a guesser from its victims). Requests without a key are not counted and not refused
here: they cost no lookup (the authenticator remembers "keys are on").

Each failure is logged as a WARNING with the address and the presented key's public prefix,
never the key. The log cannot be flooded: an address is logged at most ``limit`` times a
minute, and the process logs at most :data:`LOG_LINES_PER_MINUTE` failures a minute in all (a
spray from many addresses), then one line saying how many it left out.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from app.services.errors import QuotaExceededError, UnauthorizedError
from app.services.keys import public_prefix
from app.services.ratelimit import WINDOW_S, RateLimiter

log = logging.getLogger(__name__)

LOG_LINES_PER_MINUTE = 100


class _LogBudget:
    """At most ``lines`` log lines per minute window; says how many were left out."""

    def __init__(self, lines: int, clock: Callable[[], float]) -> None:
        self._lines = lines
        self._clock = clock
        self._lock = threading.Lock()
        self._window = -1
        self._used = 0
        self._left_out = 0

    def take(self) -> bool:
        """Whether one more line may be logged now."""
        window = int(self._clock() // WINDOW_S)
        with self._lock:
            if window != self._window:
                if self._left_out:
                    log.warning(
                        "%d failed authentications were not logged in the last minute", self._left_out
                    )
                self._window, self._used, self._left_out = window, 0, 0
            if self._used < self._lines:
                self._used += 1
                return True
            if self._left_out == 0:
                log.warning(
                    "more than %d failed authentications this minute: the rest are not logged", self._lines
                )
            self._left_out += 1
            return False


class FailedAuthentications:
    def __init__(
        self,
        limiter: RateLimiter,
        *,
        log_lines_per_minute: int = LOG_LINES_PER_MINUTE,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self._limiter = limiter
        self._budget = _LogBudget(log_lines_per_minute, clock)

    @staticmethod
    def _name(address: str) -> str:
        return f"authfail:{address}"

    def check(self, address: str) -> None:
        """QuotaExceededError when ``address`` has used up its failures this minute."""
        wait_s = self._limiter.used_up(self._name(address))
        if wait_s is not None:
            raise QuotaExceededError(
                f"{self._limiter.limit} failed authentications from this address in a minute "
                f"(SARPLAN_AUTH_FAILURES_PER_MINUTE); requests with a key are refused for {wait_s} s",
                retry_after_s=wait_s,
            )

    def record(self, address: str, authorization: str | None, refusal: UnauthorizedError) -> None:
        """Count a failed authentication of ``address`` and log it."""
        count = self._limiter.add(self._name(address))
        if not self._budget.take():
            return
        prefix = public_prefix(authorization)
        log.warning(
            "failed authentication from %s (key %s): %s",
            address,
            f"{prefix}..." if prefix is not None else "not a sarplan key",
            refusal.detail,
        )
        if count == self._limiter.limit and self._budget.take():
            log.warning(
                "%s reached %d failed authentications this minute: its requests with a key get 429 "
                "until the minute ends",
                address,
                count,
            )
