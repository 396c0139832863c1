"""Per-key request rate: at most ``limit`` requests in each fixed minute window (and, with the
same counters, the failed authentications of :mod:`app.services.auth_failures`).

A fixed window is simple and shared cheaply through Redis (one INCR per request), at the price
of letting a client make up to twice the limit across a window boundary. With a broker the
counts live in Redis, so every API process of the service sees the same counts; without one
(embedded mode, one process) they live in memory. If Redis cannot be reached the API process
counts in memory meanwhile: reads must keep working while the broker is down.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Protocol

import redis

from app.services.errors import QuotaExceededError

log = logging.getLogger(__name__)

WINDOW_S = 60


class Counter(Protocol):
    def incr(self, name: str, window: int) -> int:
        """Count one more request of ``name`` in ``window``; the count so far, this one included."""

    def get(self, name: str, window: int) -> int:
        """The count of ``name`` in ``window`` so far (counting nothing)."""


class MemoryCounter:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._window = -1
        self._counts: dict[str, int] = {}

    def incr(self, name: str, window: int) -> int:
        with self._lock:
            if window != self._window:
                self._window, self._counts = window, {}
            self._counts[name] = self._counts.get(name, 0) + 1
            return self._counts[name]

    def get(self, name: str, window: int) -> int:
        with self._lock:
            return self._counts.get(name, 0) if window == self._window else 0


class RedisCounter:
    def __init__(self, url: str, namespace: str) -> None:
        self._client = redis.Redis.from_url(url, socket_timeout=1, socket_connect_timeout=1)
        self._namespace = namespace
        self._fallback = MemoryCounter()

    def _key(self, name: str, window: int) -> str:
        return f"sarplan:rate:{self._namespace}:{window}:{name}"

    def incr(self, name: str, window: int) -> int:
        key = self._key(name, window)
        try:
            pipe = self._client.pipeline()
            pipe.incr(key)
            pipe.expire(key, 2 * WINDOW_S)
            count, _ = pipe.execute()
            return int(count)
        except redis.RedisError as exc:
            log.warning("rate limit counts kept in memory: Redis unavailable (%s)", exc)
            return self._fallback.incr(name, window)

    def get(self, name: str, window: int) -> int:
        try:
            count = self._client.get(self._key(name, window))
        except redis.RedisError as exc:
            log.warning("rate limit counts read from memory: Redis unavailable (%s)", exc)
            return self._fallback.get(name, window)
        return int(count) if count is not None else 0


class RateLimiter:
    def __init__(self, counter: Counter, limit: int, clock: Callable[[], float] = time.time) -> None:
        self._counter = counter
        self._limit = limit
        self._clock = clock

    @property
    def limit(self) -> int:
        return self._limit

    def hit(self, name: str) -> None:
        """Count a request of ``name``; QuotaExceededError (with the seconds to the next window)
        when it is over the limit."""
        now = self._clock()
        window = int(now // WINDOW_S)
        count = self._counter.incr(name, window)
        if count > self._limit:
            wait_s = _wait_s(now, window)
            raise QuotaExceededError(
                f"more than {self._limit} requests in a minute; wait {wait_s} s", retry_after_s=wait_s
            )

    def add(self, name: str) -> int:
        """Count one more of ``name`` in this window; the count so far, this one included."""
        return self._counter.incr(name, int(self._clock() // WINDOW_S))

    def used_up(self, name: str) -> int | None:
        """The seconds to the next window when ``name`` has reached the limit in this one, else
        None; counts nothing."""
        now = self._clock()
        window = int(now // WINDOW_S)
        return _wait_s(now, window) if self._counter.get(name, window) >= self._limit else None


def _wait_s(now: float, window: int) -> int:
    return max(1, math.ceil((window + 1) * WINDOW_S - now))
