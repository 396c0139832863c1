"""Never lose or stall a mission: find missions nobody is running and get them running again.

Every worker's main process, the embedded process and the API each run one reconciler, every
``reconcile_interval_s``. A round:

1. running (or canceling) missions whose lease expired with no attempt left end ``failed``
   (worker-lost), expired canceling missions end ``canceled``;
2. running missions whose lease expired with attempts left go back to ``queued``;
3. every queued mission needs one send waiting in the dispatcher (a send is a doorbell: the
   planner that takes it claims the mission the fair share picks, app/db/fair_share.py). When
   fewer sends wait than missions are queued, missions sent longer than ``requeue_after_s``
   ago (or never) are sent again, oldest first, until the counts match; the others due have
   their send time refreshed. A compare-and-set on the send time lets one reconciler send each.
   The first round of a process looks at every queued mission, however recently it was sent:
   one sent to a process that has since died (an embedded restart) runs at once.

Steps 1 and 2 run only once this reconciler has reached the database for ``lease_grace_s``
without interruption: after an outage every live owner gets the time to renew its lease before
anyone decides it is dead. Sending a mission twice is harmless: the claim is a compare-and-set.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import timedelta

from sqlalchemy.engine import Engine

from app.config import Settings
from app.db import repository as repo
from app.db.engine import is_unavailable, session_scope
from app.db.models import utcnow
from app.services.errors import WorkerLostError, problem_document
from app.services.queue import Dispatcher

log = logging.getLogger(__name__)


@dataclass
class RoundReport:
    ended: int = 0
    requeued: list[str] = field(default_factory=list)
    sent: list[str] = field(default_factory=list)
    leases_checked: bool = False


class Reconciler:
    def __init__(
        self,
        engine: Engine,
        dispatcher: Dispatcher,
        settings: Settings,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._engine = engine
        self._dispatcher = dispatcher
        self._settings = settings
        self._clock = clock
        self._reachable_since: float | None = None
        self._swept = False

    def run_once(self) -> RoundReport:
        """One round; raises when the database cannot be reached (the next round retries)."""
        report = RoundReport()
        try:
            if self._reachable_since is None:
                with session_scope(self._engine) as session:
                    repo.ping(session)
                self._reachable_since = self._clock()
            if self._clock() - self._reachable_since >= self._settings.lease_grace_s:
                self._expire_leases(report)
            self._send_due(report)
        except Exception as exc:
            if is_unavailable(exc):
                self._reachable_since = None
            raise
        return report

    def _expire_leases(self, report: RoundReport) -> None:
        settings = self._settings
        now = utcnow()
        lost = WorkerLostError(
            f"the mission's process was lost (died, was killed or stalled past its lease of "
            f"{settings.lease_s:g} s) on each of its {settings.max_attempts} attempts"
        )
        with session_scope(self._engine) as session:
            report.ended = repo.fail_exhausted(
                session, now=now, max_attempts=settings.max_attempts, error=problem_document(lost)
            )
            report.requeued = repo.requeue_expired(session, now=now, max_attempts=settings.max_attempts)
        report.leases_checked = True
        if report.ended or report.requeued:
            log.warning(
                "reconciler: %d mission(s) ended, %d given back to the queue after their lease expired: %s",
                report.ended,
                len(report.requeued),
                ", ".join(report.requeued),
            )

    def _send_due(self, report: RoundReport) -> None:
        now = utcnow()
        sent_before = now if not self._swept else now - timedelta(seconds=self._settings.requeue_after_s)
        with session_scope(self._engine) as session:
            due = repo.queued_not_sent_since(session, sent_before=sent_before)
            queued = repo.count_claimable(session, max_attempts=self._settings.max_attempts) if due else 0
        self._swept = True
        if not due:
            return
        try:
            waiting = self._dispatcher.waiting()
        except Exception as exc:
            log.warning("reconciler: cannot tell how many sends the queue holds (%s)", exc)
            waiting = None
        # Sends missing: the queued missions no waiting send will reach (all due ones if unknown).
        missing = len(due) if waiting is None else min(len(due), queued - waiting)
        for mission_id, seen in due:
            with session_scope(self._engine) as session:
                if not repo.take_for_send(session, mission_id, seen=seen, now=now):
                    continue  # another reconciler took it
            if len(report.sent) >= missing:
                continue  # a waiting send will reach it: its send time is refreshed, nothing is sent
            try:
                self._dispatcher.send(mission_id)
            except Exception as exc:
                log.warning(
                    "reconciler: mission %s could not be sent (%s); next round retries", mission_id, exc
                )
                with session_scope(self._engine) as session:
                    repo.untake_for_send(session, mission_id, taken=now)
                continue
            report.sent.append(mission_id)
        if report.sent:
            log.info(
                "reconciler: %d queued mission(s), %s send(s) waiting: sent %d: %s",
                queued,
                "unknown" if waiting is None else waiting,
                len(report.sent),
                ", ".join(report.sent),
            )


class ReconcilerThread:
    """A reconciler round every ``interval_s`` in a daemon thread (worker main process, API)."""

    def __init__(self, reconciler: Reconciler, interval_s: float, *, name: str = "reconciler") -> None:
        self._reconciler = reconciler
        self._interval_s = interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=30)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._reconciler.run_once()
            except Exception as exc:
                if is_unavailable(exc):
                    log.warning(
                        "reconciler: database unreachable (%s); next round in %g s",
                        type(exc).__name__,
                        self._interval_s,
                    )
                else:
                    log.exception("reconciler round failed")
            self._stop.wait(self._interval_s)
