"""Thin tasks: take an id, run the shared mission runner, keep nothing in the result backend."""

from __future__ import annotations

from celery.exceptions import SoftTimeLimitExceeded

from app.config import get_settings
from app.services.queue import PLAN_MISSION_TASK
from app.services.runner import run_mission
from workers.celery_app import celery_app, get_engine


@celery_app.task(name=PLAN_MISSION_TASK, ignore_result=True)  # type: ignore[untyped-decorator]
def plan_mission(mission_id: str) -> str:
    """Plan mission ``mission_id``; a redelivery for a mission already claimed does nothing."""
    outcome = run_mission(
        get_engine(),
        mission_id,
        get_settings(),
        time_limit_errors=(SoftTimeLimitExceeded,),
    )
    return outcome.value
