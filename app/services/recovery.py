"""Never lose a mission: find missions nobody is running and send them again.

A mission can be orphaned when the broker was down at POST time (the row is committed, the send
failed), when a worker died past its hard time limit, or when the embedded process stopped.
Sending a mission twice is harmless: the claim is a compare-and-set, so the extra delivery does
nothing.
"""

from __future__ import annotations

import logging
from datetime import timedelta

from sqlalchemy.engine import Engine

from app.config import Settings
from app.db import repository as repo
from app.db.engine import session_scope
from app.db.models import utcnow
from app.services.errors import WorkerLostError, problem_document
from app.services.missions import send_committed
from app.services.queue import Dispatcher

log = logging.getLogger(__name__)


def resend_orphans(
    engine: Engine, dispatcher: Dispatcher, settings: Settings, *, at_startup: bool = False
) -> list[str]:
    """Send every orphaned mission again; the ids sent, oldest first.

    In embedded mode at start-up every queued mission is orphaned (its pool died with the last
    process) and so is every running one; otherwise a queued mission is orphaned only once its
    message is older than the broker's visibility timeout, and a running one once its lease
    (the task's hard time limit) has expired.
    """
    now = utcnow()
    embedded_restart = at_startup and settings.embedded
    enqueued_before = (
        now if embedded_restart else now - timedelta(seconds=settings.broker_visibility_timeout_s)
    )
    with session_scope(engine) as session:
        if embedded_restart:
            repo.expire_leases(session, now=now)
        worker_lost = WorkerLostError(
            f"the mission's worker was lost on each of its {settings.max_attempts} attempts"
        )
        repo.fail_exhausted(
            session, now=now, max_attempts=settings.max_attempts, error=problem_document(worker_lost)
        )
        ids = repo.missions_to_resend(
            session, now=now, enqueued_before=enqueued_before, max_attempts=settings.max_attempts
        )
    if ids:
        log.info("re-sending %d orphaned mission(s): %s", len(ids), ", ".join(ids))
    return send_committed(engine, dispatcher, ids)
