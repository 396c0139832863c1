"""Embedded mode: the same ``run_mission`` in a thread pool inside the API process.

Used when no broker is configured (a laptop, no servers). Missions are durable in the database
before they are submitted, and the pool is refilled from the database at start-up, so a mission
accepted before a crash is planned after the restart.
"""

from __future__ import annotations

import logging
import threading
from concurrent.futures import Future, ThreadPoolExecutor

from sqlalchemy.engine import Engine

from app.config import Settings
from app.services.runner import RunOutcome, run_mission

log = logging.getLogger(__name__)


class EmbeddedDispatcher:
    """A :class:`~app.services.queue.Dispatcher` backed by a local thread pool."""

    def __init__(self, engine: Engine, settings: Settings) -> None:
        self._engine = engine
        self._settings = settings
        self._shutdown = threading.Event()
        self._pool = ThreadPoolExecutor(
            max_workers=settings.embedded_workers, thread_name_prefix="sarplan-planner"
        )
        self._lock = threading.Lock()
        self._pending: set[Future[RunOutcome]] = set()

    def send(self, mission_id: str) -> None:
        if self._shutdown.is_set():
            # The mission stays queued in the database; the next start-up picks it up.
            log.info("not running mission %s: shutting down", mission_id)
            return
        future = self._pool.submit(self._run, mission_id)
        with self._lock:
            self._pending.add(future)
        future.add_done_callback(self._forget)

    def ping(self) -> None:
        if self._shutdown.is_set():
            raise RuntimeError("the embedded worker pool is shutting down")

    def _run(self, mission_id: str) -> RunOutcome:
        try:
            return run_mission(self._engine, mission_id, self._settings, shutdown=self._shutdown)
        except Exception:
            # The database was unreachable while recording the outcome: the mission keeps its
            # state and the periodic recovery sends it again once its lease expires.
            log.exception("embedded run of mission %s failed", mission_id)
            raise

    def _forget(self, future: Future[RunOutcome]) -> None:
        with self._lock:
            self._pending.discard(future)

    def idle(self) -> bool:
        """No mission is queued in or running on the pool."""
        with self._lock:
            return not self._pending

    def close(self) -> None:
        """Stop running searches at their next trial (they go back to ``queued``) and wait."""
        self._shutdown.set()
        self._pool.shutdown(wait=True, cancel_futures=True)
