"""Sending missions to be planned: by task name to Celery, or to the in-process pool.

The app never imports ``workers``; both sides build their Celery configuration from
:func:`celery_config`, so the client and the worker cannot disagree on serialisation or queues.
"""

from __future__ import annotations

import logging
from typing import Any, Protocol

from celery import Celery

from app.config import Settings

log = logging.getLogger(__name__)

PLAN_MISSION_TASK = "sarplan.plan_mission"


def celery_config(settings: Settings) -> dict[str, Any]:
    """Celery settings shared by the API (sending) and the workers (running)."""
    transport = {"visibility_timeout": int(settings.broker_visibility_timeout_s)}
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
        "worker_hijack_root_logger": False,
    }


class Dispatcher(Protocol):
    """Something that will, eventually, run ``run_mission`` for a committed mission."""

    def send(self, mission_id: str) -> None: ...

    def ping(self) -> None:
        """Raise if missions cannot be sent now."""


class CeleryDispatcher:
    """Sends ``sarplan.plan_mission(mission_id)`` by name to the broker."""

    def __init__(self, settings: Settings) -> None:
        self._app = Celery("sarplan-api", set_as_current=False)
        self._app.conf.update(celery_config(settings))

    def send(self, mission_id: str) -> None:
        self._app.send_task(PLAN_MISSION_TASK, args=[mission_id])
        log.info("sent mission %s to the broker", mission_id)

    def ping(self) -> None:
        with self._app.connection_for_write() as connection:
            connection.ensure_connection(max_retries=1, timeout=2)

    def close(self) -> None:
        self._app.close()
