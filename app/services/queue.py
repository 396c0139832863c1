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
        # A worker takes a message only when one of its planning processes is free, after a
        # reconnect too (Celery's reduced prefetch then still lets a busy worker reserve one
        # message more than it can run, which the reconciler cannot tell from a lost one; see
        # CeleryDispatcher.waiting). A message is a doorbell (app/db/fair_share.py): the fair
        # share picks the mission when a planner is free, so reserving ahead buys nothing.
        "worker_prefetch_multiplier": 1,
        "worker_disable_prefetch": True,
        # A broker outage leaves running missions running: the database, not the message, is
        # their record (their lost messages' acks do nothing). Cancelling them would throw away
        # their search and an attempt for an outage of the broker only.
        "worker_cancel_long_running_tasks_on_connection_loss": False,
        "task_soft_time_limit": settings.task_soft_time_limit_s,
        "task_time_limit": settings.task_time_limit_s,
        # Redis redelivers an unacknowledged message after this; it must outlast the hard limit.
        "broker_transport_options": transport,
        "result_backend_transport_options": transport,
        "task_default_queue": settings.task_queue,
        "task_routes": {PLAN_MISSION_TASK: {"queue": settings.task_queue}},
        # Workers outlive broker outages, at start-up and later: reconnect for ever (the missions
        # are in the database; a reconciler sends again what the broker lost).
        "broker_connection_retry_on_startup": True,
        "broker_connection_retry": True,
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
    """Something that will, eventually, run ``run_mission`` once per send.

    A send is a doorbell: the planner that takes it claims the queued mission the fair share
    picks then (app/db/fair_share.py); the mission it names is a hint for the logs. Every queued
    mission needs one send waiting, and a send too many finds nothing and does nothing."""

    def send(self, mission_id: str) -> None: ...

    def ping(self) -> None:
        """Raise if missions cannot be sent now."""

    def waiting(self) -> int | None:
        """How many sends wait for a free planner (None when that cannot be told: the
        reconciler then sends every mission due)."""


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

    def waiting(self) -> int | None:
        """The messages in the Redis transport's lists (the queue and its priority lists).
        Messages delivered and not acknowledged (kombu's ``unacked`` hash) are not counted: a
        worker takes a message only when one of its planning processes is free (no prefetch,
        see :func:`celery_config`), so those are the messages of running missions, or of a
        worker that died, whose missions need a send again."""
        if self._redis is None:
            return None
        keys = [self._queue, *(f"{self._queue}\x06\x16{p}" for p in _PRIORITY_STEPS)]
        try:
            return sum(int(self._redis.llen(key)) for key in keys)
        except redis.RedisError as exc:
            log.warning("could not read the broker's queue (%s); due missions are sent again", exc)
            return None

    def close(self) -> None:
        self._app.close()
        if self._redis is not None:
            self._redis.close()
