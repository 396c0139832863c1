"""The Celery application of the workers (``celery -A workers.celery_app worker``).

Configuration comes from :func:`app.services.queue.celery_config`, shared with the API that
sends the tasks. Each worker process builds its own database engine after the fork.
"""

from __future__ import annotations

import logging
from typing import Any

from celery import Celery
from celery.signals import worker_process_init, worker_process_shutdown
from sqlalchemy.engine import Engine

from app.config import get_settings
from app.db.engine import make_engine
from app.services.queue import celery_config

log = logging.getLogger(__name__)

celery_app = Celery("sarplan", include=["workers.tasks"])
celery_app.conf.update(celery_config(get_settings()))

_engine: Engine | None = None


@worker_process_init.connect  # type: ignore[untyped-decorator]
def _create_engine_after_fork(**_: Any) -> None:
    """A connection pool must never cross a fork: drop what the parent had, start afresh."""
    global _engine
    if _engine is not None:
        _engine.dispose(close=False)
    _engine = make_engine(get_settings().database_url)


@worker_process_shutdown.connect  # type: ignore[untyped-decorator]
def _dispose_engine(**_: Any) -> None:
    if _engine is not None:
        _engine.dispose()


def get_engine() -> Engine:
    """This process's engine (created lazily by pools that do not fork, e.g. solo)."""
    global _engine
    if _engine is None:
        _engine = make_engine(get_settings().database_url)
    return _engine
