"""Wake-ups for event streams (issue 21): "something changed on channel C", across processes.

A stream (``GET /missions/{id}/events``, ``GET /executions/{id}/events``) reads what it sends
from the database, which is the one record of what happened; a notification only tells it to
look now instead of at its next poll. So a lost notification delays an event by at most the poll
interval and loses nothing, and resuming with ``Last-Event-ID`` is exact.

- :class:`LocalNotifier` (embedded mode: one API process): waiters in this process.
- :class:`RedisNotifier` (broker mode): ``PUBLISH sarplan:<queue>:events <channel>`` on Redis,
  which every API process subscribes to (a listener thread), so a report stored by one API
  process wakes the streams of another, and a worker's progress wakes them all.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import threading
from collections import defaultdict

import redis

log = logging.getLogger(__name__)


def mission_channel(mission_id: str) -> str:
    return f"mission:{mission_id}"


def execution_channel(execution_id: str) -> str:
    return f"execution:{execution_id}"


class LocalNotifier:
    """Waiters of this process, woken by :meth:`publish` from any thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._waiters: dict[str, set[tuple[asyncio.AbstractEventLoop, asyncio.Event]]] = defaultdict(set)

    def publish(self, channel: str) -> None:
        self._wake(channel)

    def _wake(self, channel: str) -> None:
        with self._lock:
            waiters = list(self._waiters.get(channel, ()))
        for loop, event in waiters:
            with contextlib.suppress(RuntimeError):  # its loop has closed: the stream is gone
                loop.call_soon_threadsafe(event.set)

    async def wait(self, channel: str, timeout_s: float) -> bool:
        """True when ``channel`` was published within ``timeout_s``."""
        event = asyncio.Event()
        entry = (asyncio.get_running_loop(), event)
        with self._lock:
            self._waiters[channel].add(entry)
        try:
            await asyncio.wait_for(event.wait(), timeout_s)
            return True
        except TimeoutError:
            return False
        finally:
            with self._lock:
                waiters = self._waiters.get(channel)
                if waiters is not None:
                    waiters.discard(entry)
                    if not waiters:
                        del self._waiters[channel]

    def close(self) -> None:
        pass


class RedisNotifier(LocalNotifier):
    """Publishes on Redis and wakes this process's waiters for what any process publishes. If
    Redis is down, publishing logs and goes on (the streams poll)."""

    def __init__(self, url: str, queue: str) -> None:
        super().__init__()
        self._topic = f"sarplan:{queue}:events"
        self._redis = redis.Redis.from_url(url, socket_timeout=5, socket_connect_timeout=2)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._listen, name="sarplan-events", daemon=True)
        self._thread.start()

    def publish(self, channel: str) -> None:
        try:
            self._redis.publish(self._topic, channel)
        except redis.RedisError as exc:
            log.warning("event notification not published (streams will poll): %s", exc)
            self._wake(channel)

    def _listen(self) -> None:
        while not self._stop.is_set():
            try:
                pubsub = self._redis.pubsub(ignore_subscribe_messages=True)
                pubsub.subscribe(self._topic)
                while not self._stop.is_set():
                    message = pubsub.get_message(timeout=1.0)
                    if message is not None and message["type"] == "message":
                        self._wake(message["data"].decode())
            except redis.RedisError as exc:
                log.warning("event notifications lost for now (streams poll): %s", exc)
                self._stop.wait(2.0)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._redis.close()


@functools.cache
def _client(url: str) -> redis.Redis:
    """One client (and connection pool) per URL for the process's one-off notifications, not a
    connection per notification."""
    return redis.Redis.from_url(url, socket_timeout=2, socket_connect_timeout=1)


def publish_to_redis(url: str | None, queue: str, channel: str) -> None:
    """A one-off notification from a process that holds no notifier (a worker); nothing without
    Redis or when it is down."""
    if not url or not url.startswith(("redis://", "rediss://")):
        return
    try:
        _client(url).publish(f"sarplan:{queue}:events", channel)
    except redis.RedisError as exc:
        log.debug("event notification not published: %s", exc)
