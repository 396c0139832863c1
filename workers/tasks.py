"""Thin tasks: take an id, run the shared mission runner, keep nothing in the result backend."""

from __future__ import annotations

import os
from typing import Any

from celery.exceptions import Reject, SoftTimeLimitExceeded

from app.config import get_settings
from app.services.errors import DatabaseUnavailableError
from app.services.queue import PLAN_MISSION_TASK, CeleryDispatcher
from app.services.runner import RunOutcome, run_mission
from workers.celery_app import celery_app, get_engine, process_name

_dispatcher: CeleryDispatcher | None = None


@celery_app.task(name=PLAN_MISSION_TASK, bind=True, ignore_result=True)  # type: ignore[untyped-decorator]
def plan_mission(self: Any, mission_id: str) -> str:
    """Plan the queued mission the fair share picks now (app/db/fair_share.py); the message's
    ``mission_id`` is a doorbell's hint, and a delivery that finds no queued mission does nothing.

    A database outage longer than ``db_retry_s`` while claiming puts the message back in the
    queue rather than acknowledging it; a mission given back at a shutdown is sent again at once
    (a doorbell: this worker stops consuming, another one takes it)."""
    settings = get_settings()
    try:
        outcome = run_mission(
            get_engine(),
            mission_id,
            settings,
            worker=process_name(self.request.hostname, os.getpid()),
            time_limit_errors=(SoftTimeLimitExceeded,),
        )
    except DatabaseUnavailableError as exc:
        raise Reject(str(exc), requeue=True) from exc
    if outcome is RunOutcome.released:
        _sender().send(mission_id)
    return outcome.value


def _sender() -> CeleryDispatcher:
    global _dispatcher
    if _dispatcher is None:
        _dispatcher = CeleryDispatcher(get_settings())
    return _dispatcher
