"""The Celery application of the workers (``celery -A workers.celery_app worker``).

Configuration comes from :func:`app.services.queue.celery_config`, shared with the API that
sends the tasks. Each pool process builds its own database engine after the fork. The worker's
main process runs a reconciler (orphaned missions back to work, see app.services.reconciler) and,
when it is told to shut down, asks its pool processes to give their missions back to the queue
so that other workers take them over at once.
"""

from __future__ import annotations

import logging
import os
import threading
from typing import Any

from celery import Celery
from celery.signals import (
    worker_process_init,
    worker_process_shutdown,
    worker_ready,
    worker_shutting_down,
)
from sqlalchemy.engine import Engine

from app.config import get_settings
from app.db import repository as repo
from app.db.engine import make_engine, session_scope
from app.services.queue import CeleryDispatcher, celery_config
from app.services.reconciler import Reconciler, ReconcilerThread
from workers import broker_log

log = logging.getLogger(__name__)
broker_log.install()

celery_app = Celery("sarplan", include=["workers.tasks"])
celery_app.conf.update(celery_config(get_settings()))

_engine: Engine | None = None
_main: dict[str, Any] = {}


@worker_process_init.connect  # type: ignore[untyped-decorator]
def _create_engine_after_fork(**_: Any) -> None:
    """A connection pool must never cross a fork: drop what the parent had, start afresh."""
    global _engine
    for inherited in (_engine, _main.get("engine")):
        if inherited is not None:
            # The parent's connections stay the parent's: forget them without closing them.
            inherited.dispose(close=False)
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


@worker_ready.connect  # type: ignore[untyped-decorator]
def _start_reconciler(sender: Any = None, **_: Any) -> None:
    """In the main process, once the pool is up."""
    settings = get_settings()
    engine = make_engine(settings.database_url)
    dispatcher = CeleryDispatcher(settings)
    thread = ReconcilerThread(
        Reconciler(engine, dispatcher, settings), settings.reconcile_interval_s, name="sarplan-reconciler"
    )
    thread.start()
    _main.update(
        engine=engine, consumer=sender, hostname=getattr(sender, "hostname", None), reconciler=thread
    )
    log.info("reconciler started (every %g s)", settings.reconcile_interval_s)


def process_name(node: str, pid: int) -> str:
    """The name a mission's ``worker`` column gives the process running it: "<node>:<pid>"."""
    return f"{node}:{pid}"


def pool_pids(consumer: Any) -> set[int]:
    """The processes that run this worker's tasks now: the prefork pool's children, and the main
    process itself (the solo and thread pools run tasks there)."""
    pool = getattr(consumer, "pool", None)
    info = getattr(pool, "info", None) if pool is not None else None
    pids = info.get("processes", []) if isinstance(info, dict) else []
    return {os.getpid(), *(int(pid) for pid in pids)}


@worker_shutting_down.connect  # type: ignore[untyped-decorator]
def _release_running_missions(sender: str | None = None, **_: Any) -> None:
    """Runs inside the signal handler: name this worker's processes, hand the database work to
    a thread and return. Only missions of these exact processes are released: another worker on
    this host (another node name, or the same name given twice by mistake) keeps its own."""
    hostname = sender or _main.get("hostname")
    engine = _main.get("engine")
    if hostname is None or engine is None:
        return
    names = {process_name(hostname, pid) for pid in pool_pids(_main.get("consumer"))}
    threading.Thread(
        target=_request_release, args=(engine, names), name="sarplan-release", daemon=True
    ).start()


def _request_release(engine: Engine, names: set[str]) -> None:
    try:
        with session_scope(engine) as session:
            asked = repo.request_release(session, workers=names)
    except Exception:
        log.exception("could not ask running missions to give themselves back; their leases will expire")
        return
    if asked:
        log.info("shutting down: %d running mission(s) asked to go back to the queue", asked)
