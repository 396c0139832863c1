"""The heartbeat of a running mission: one thread that owns every database write made while the
planner works.

Every second it reads whether the mission was canceled or its process asked to give it back;
every ``heartbeat_interval_s`` (and whenever the planner reported progress) it renews the lease
and stores the progress. The planner's thread never touches the database, so a database outage
only delays these writes: the latest progress waits in memory and is written once the database
answers again. If another attempt took the mission over, the heartbeat says so and the planner
is stopped.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from datetime import timedelta

from sqlalchemy.engine import Engine
from sqlmodel import Session

from app.config import Settings
from app.db import repository as repo
from app.db.engine import is_unavailable, session_scope
from app.db.models import MissionStatus, utcnow
from app.planner import SearchProgress
from app.services.notify import mission_channel, publish_to_redis

log = logging.getLogger(__name__)

POLL_S = 1.0
"""How often the heartbeat thread looks at the mission (cancel and release latency)."""


class Heartbeat:
    """Start with :meth:`start`, stop with :meth:`stop`; read the flags from any thread."""

    def __init__(
        self,
        engine: Engine,
        mission_id: str,
        attempt: int,
        settings: Settings,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._engine = engine
        self._mission_id = mission_id
        self._attempt = attempt
        self._settings = settings
        self._clock = clock
        self._lock = threading.Lock()
        self._pending: SearchProgress | None = None
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=f"heartbeat-{mission_id[:8]}", daemon=True)
        self._last_renewal = clock()
        self._unreachable_since: float | None = None
        self.cancel_requested = False
        self.release_requested = False
        self.lost = False
        """Another attempt owns the mission now (or it was finished by a reconciler)."""

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread after its current round."""
        self._stopped.set()
        self._thread.join()

    def record_progress(self, progress: SearchProgress) -> None:
        """The planner's ``on_progress``: keep the latest, the thread writes it."""
        with self._lock:
            self._pending = progress

    @property
    def must_stop(self) -> bool:
        return self.cancel_requested or self.release_requested or self.lost

    def _loop(self) -> None:
        while not self._stopped.wait(POLL_S):
            self.beat()

    def beat(self) -> None:
        """One round: renew (when due) or look, and write pending progress."""
        with self._lock:
            progress = self._pending
        renew = (
            progress is not None or self._clock() - self._last_renewal >= self._settings.heartbeat_interval_s
        )
        try:
            with session_scope(self._engine) as session:
                view = self._write(session, progress, renew)
        except Exception as exc:
            if not is_unavailable(exc):
                log.exception("mission %s: heartbeat failed", self._mission_id)
            elif self._unreachable_since is None:
                self._unreachable_since = self._clock()
                log.warning(
                    "mission %s: database unreachable; progress is kept until it answers", self._mission_id
                )
            return
        if self._unreachable_since is not None:
            log.info(
                "mission %s: database reachable again after %.1f s",
                self._mission_id,
                self._clock() - self._unreachable_since,
            )
            self._unreachable_since = None
        if renew:
            self._last_renewal = self._clock()
        if progress is not None:
            publish_to_redis(
                self._settings.broker_url, self._settings.task_queue, mission_channel(self._mission_id)
            )
        with self._lock:
            if self._pending is progress:
                self._pending = None
        if view is None:
            if not self.lost:
                log.warning("mission %s: attempt %d no longer owns it", self._mission_id, self._attempt)
            self.lost = True
            return
        self.cancel_requested = view.status is MissionStatus.canceling
        self.release_requested = view.release_requested

    def _write(self, session: Session, progress: SearchProgress | None, renew: bool) -> repo.Ownership | None:
        if not renew:
            return repo.owner_view(session, self._mission_id, self._attempt)
        now = utcnow()
        view = repo.heartbeat(
            session,
            self._mission_id,
            self._attempt,
            now=now,
            lease_until=now + timedelta(seconds=self._settings.lease_s),
        )
        if view is not None and progress is not None:
            repo.record_progress(
                session,
                self._mission_id,
                self._attempt,
                trying_fleet_size=progress.trying_fleet_size,
                trials=progress.trials,
                best=progress.best,
            )
        return view
