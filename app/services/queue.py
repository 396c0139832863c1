"""Sending missions to be planned: by task name to Celery, or to the in-process pool.

The app never imports ``workers``; both sides build their Celery configuration from
:func:`celery_config`, so the client and the worker cannot disagree on serialisation or queues.
"""

from __future__ import annotations

import logging
import time
from typing import Any, Protocol

import redis
from celery import Celery

from app.config import Settings

log = logging.getLogger(__name__)

PLAN_MISSION_TASK = "sarplan.plan_mission"

# kombu's Redis transport: one list per priority step (the queue name, then name + sep + step).
_PRIORITY_STEPS = (3, 6, 9)
_MAX_INSPECTED = 10_000


_SEND_TIMEOUT_S = 2.0
_PING_TRUST_S = 1.0


def celery_config(settings: Settings) -> dict[str, Any]:
    """Celery settings shared by the API (sending) and the workers (running)."""
    transport = {
        "visibility_timeout": int(settings.broker_visibility_timeout_s),
        # A broker that does not answer fails a send or a poll in seconds, not minutes.
        "socket_timeout": 5,
        "socket_connect_timeout": _SEND_TIMEOUT_S,
    }
    return {
        "broker_url": settings.broker_url,
        # No result backend: the database is the record of every mission's state.
        "result_backend": None,
        "task_ignore_result": True,
        "task_serializer": "json",
        "result_serializer": "json",
        "accept_content": ["json"],
        "task_acks_late": True,
        "task_reject_on_worker_lost": True,
        "worker_prefetch_multiplier": 1,
        "task_soft_time_limit": settings.task_soft_time_limit_s,
        "task_time_limit": settings.task_time_limit_s,
        # Redis redelivers an unacknowledged message after this; it must outlast the hard limit.
        "broker_transport_options": transport,
        "result_backend_transport_options": transport,
        "task_default_queue": settings.task_queue,
        "task_routes": {PLAN_MISSION_TASK: {"queue": settings.task_queue}},
        "broker_connection_retry_on_startup": True,
        # Workers outlive broker outages: reconnect for ever (the missions are in the database).
        "broker_connection_max_retries": None,
        "broker_connection_timeout": _SEND_TIMEOUT_S,
        # A send from the API fails fast when the broker is down; the reconciler sends later.
        "task_publish_retry_policy": {
            "max_retries": 1,
            "interval_start": 0.2,
            "interval_step": 0.5,
            "interval_max": 1.0,
        },
        "worker_concurrency": settings.worker_concurrency,
        "worker_max_tasks_per_child": settings.worker_max_tasks_per_child,
        "worker_max_memory_per_child": settings.worker_max_memory_mb * 1024,  # Celery counts KiB
        "worker_hijack_root_logger": False,
    }


class Dispatcher(Protocol):
    """Something that will, eventually, run ``run_mission`` for a committed mission."""

    def send(self, mission_id: str) -> None: ...

    def ping(self) -> None:
        """Raise if missions cannot be sent now."""

    def holding(self, mission_ids: list[str]) -> set[str]:
        """Those of ``mission_ids`` known to wait in the queue or to be delivered and not yet
        acknowledged (empty when that cannot be told: the reconciler then sends again)."""


class CeleryDispatcher:
    """Sends ``sarplan.plan_mission(mission_id)`` by name to the broker."""

    def __init__(self, settings: Settings) -> None:
        self._app = Celery("sarplan-api", set_as_current=False)
        self._app.conf.update(celery_config(settings))
        self._queue = settings.task_queue
        self._last_ok = -_PING_TRUST_S
        self._redis = (
            redis.Redis.from_url(settings.broker_url, socket_timeout=5, socket_connect_timeout=2)
            if settings.broker_url and settings.broker_url.startswith(("redis://", "rediss://"))
            else None
        )

    def send(self, mission_id: str) -> None:
        self._app.send_task(PLAN_MISSION_TASK, args=[mission_id])
        log.info("sent mission %s to the broker", mission_id)

    def ping(self) -> None:
        """Raise if the broker cannot be reached; a success is trusted for a second (POST calls
        this before storing a mission)."""
        if time.monotonic() - self._last_ok < _PING_TRUST_S:
            return
        with self._app.connection_for_write() as connection:
            connection.ensure_connection(max_retries=1, timeout=_SEND_TIMEOUT_S)
        self._last_ok = time.monotonic()

    def holding(self, mission_ids: list[str]) -> set[str]:
        """Reads the Redis transport's lists (the queue and its priority lists); task arguments
        are in plain text in each message's headers. Messages delivered and not acknowledged are
        not counted: their worker may have died, and a second delivery is harmless."""
        if not mission_ids or self._redis is None:
            return set()
        try:
            messages = self._messages()
        except redis.RedisError:
            log.warning("could not read the broker's queue; orphans are sent again")
            return set()
        if messages is None:
            return set()
        return {mission_id for mission_id in mission_ids if mission_id.encode() in messages}

    def _messages(self) -> bytes | None:
        assert self._redis is not None
        keys = [self._queue, *(f"{self._queue}\x06\x16{p}" for p in _PRIORITY_STEPS)]
        if sum(int(self._redis.llen(key)) for key in keys) > _MAX_INSPECTED:
            return None
        chunks: list[Any] = []
        for key in keys:
            chunks.extend(self._redis.lrange(key, 0, -1))
        return b"\n".join(c if isinstance(c, bytes) else str(c).encode() for c in chunks)

    def close(self) -> None:
        self._app.close()
        if self._redis is not None:
            self._redis.close()
