"""Running one mission: the body of the Celery task and of the embedded child processes.

claim (the mission the fair share picks, app/db/fair_share.py, by compare-and-set, waiting out
a database outage) -> plan in this process's solver process (app.services.solver_supervisor),
with a heartbeat thread renewing the lease and writing progress -> plan, trials and status in one
transaction (again waiting out an outage). Every outcome is written to the database; nothing is
returned through the queue.
"""

from __future__ import annotations

import logging
import time
from datetime import datetime, timedelta
from enum import StrEnum
from typing import Protocol

from sqlalchemy.engine import Engine
from sqlmodel import Session

from app.config import Settings
from app.db import fair_share
from app.db import repository as repo
from app.db.engine import session_scope
from app.db.models import Mission, MissionStatus, utcnow
from app.planner import Plan, PlanningCanceled, PlanningTimeLimit, SarplanError, Trial
from app.services.db_retry import with_db_retry
from app.services.errors import (
    InternalError,
    PlanningTimeLimitError,
    problem_document,
)
from app.services.heartbeat import Heartbeat
from app.services.notify import mission_channel, publish_to_redis
from app.services.solver_job import PlanJob
from app.services.solver_supervisor import solver_pool

log = logging.getLogger(__name__)


class RunOutcome(StrEnum):
    skipped = "skipped"  # not claimable: already running, finished, canceled or unknown
    succeeded = "succeeded"
    failed = "failed"
    canceled = "canceled"
    released = "released"  # stopped for a shutdown and put back in the queue
    lost = "lost"  # another attempt took the mission over meanwhile


class ShutdownFlag(Protocol):
    """A threading.Event or a multiprocessing Event."""

    def is_set(self) -> bool: ...


def run_mission(
    engine: Engine,
    hint: str | None,
    settings: Settings,
    *,
    worker: str,
    shutdown: ShutdownFlag | None = None,
    time_limit_errors: tuple[type[BaseException], ...] = (),
) -> RunOutcome:
    """Claim for process ``worker`` ("<node>:<pid>") the queued mission the fair share picks
    (app/db/fair_share.py) and plan it. A delivery is a doorbell: ``hint``, the mission its
    message names, is only logged, so a delivery finds the mission that should run now, whoever
    sent it. A delivery that finds no queued mission (a second delivery of a mission already
    claimed, whose own delivery then finds nothing) changes nothing and returns ``skipped``.

    ``shutdown`` set (embedded pool stopping) or a release requested through the database
    (worker shutting down) stops the search and gives the mission back to the queue;
    ``time_limit_errors`` are the exceptions the host raises at its soft time limit (Celery's
    SoftTimeLimitExceeded), reported as a planning time limit rather than an internal error.
    """
    claimed = with_db_retry(
        lambda: _claim(engine, settings, worker),
        what=f"claiming a mission (delivery for {hint})",
        patience_s=settings.db_retry_s,
    )
    if claimed is None:
        log.info("no mission is queued; the delivery for %s does nothing", hint)
        return RunOutcome.skipped
    attempt, mission = claimed
    mission_id = mission.id
    log.info(
        "mission %s (tenant %s): attempt %d started by %s (delivery for %s)",
        mission_id,
        mission.tenant,
        attempt,
        worker,
        hint,
    )
    heart = Heartbeat(engine, mission_id, attempt, settings)
    heart.start()
    try:
        parent = _parent_plan(engine, mission.parent_id) if mission.parent_id is not None else None
        result = _plan(mission, settings, heart, shutdown, time_limit_errors, parent)
        if heart.lost:
            return RunOutcome.lost
        # The heartbeat keeps renewing the lease while the outcome waits out an outage, so that
        # no reconciler gives the mission to another process once the database is back.
        outcome = with_db_retry(
            lambda: _record_result(engine, mission_id, attempt, result),
            what=f"recording the outcome of mission {mission_id}",
            patience_s=settings.db_retry_s,
        )
        publish_to_redis(settings.broker_url, settings.task_queue, mission_channel(mission_id))
        return outcome
    finally:
        heart.stop()


def _claim(engine: Engine, settings: Settings, worker: str) -> tuple[int, Mission] | None:
    now = utcnow()
    with session_scope(engine) as session:
        claimed = fair_share.claim_next(
            session,
            now=now,
            lease_until=now + timedelta(seconds=settings.lease_s),
            max_attempts=settings.max_attempts,
            worker=worker,
        )
        mission = repo.get_mission(session, claimed[0]) if claimed is not None else None
    if claimed is None or mission is None:
        return None
    return claimed[1], mission


_Result = Plan | SarplanError


def _parent_plan(engine: Engine, parent_id: str) -> Plan | None:
    """A replan's parent plan (stored when the parent succeeded; plans never change)."""
    with session_scope(engine) as session:
        row = repo.get_plan(session, parent_id)
        return Plan.model_validate(row.document) if row is not None else None


def _plan(
    mission: Mission,
    settings: Settings,
    heart: Heartbeat,
    shutdown: ShutdownFlag | None,
    time_limit_errors: tuple[type[BaseException], ...],
    parent: Plan | None = None,
) -> _Result:
    """The plan, or the error that ended the search (never raised: the caller records it).

    The planner runs in a solver process (app.services.solver_supervisor), which a stop, the
    deadline or the soft time limit ends within a grace, killing it if need be."""

    def should_stop() -> bool:
        return heart.must_stop or (shutdown is not None and shutdown.is_set())

    if mission.replan is not None and parent is None:
        return InternalError(f"the plan of mission {mission.parent_id} this replan continues is gone")
    # The budget covers everything from here on: parsing, model builds, solves.
    job = PlanJob(
        scenario=mission.scenario,
        profiles=mission.profiles or [mission.profile],
        limits=settings.planner_limits,
        solver_time_limit_s=settings.solver_time_limit_s,
        solver_threads=settings.solver_threads,
        deadline=time.monotonic() + settings.mission_time_limit_s,
        replan=mission.replan,
        parent=parent,
        curve_fleet_sizes=mission.curve_fleet_sizes,
    )
    pool = solver_pool(settings)
    try:
        with pool.acquire() as solver:
            result = solver.run(job, should_stop=should_stop, on_progress=heart.record_progress)
    except time_limit_errors:
        return PlanningTimeLimitError(
            f"the task's soft time limit ({settings.task_soft_time_limit_s:g} s) was reached"
        )
    except Exception as exc:
        log.exception("mission %s: planning crashed", mission.id)
        return InternalError(f"planning failed unexpectedly ({type(exc).__name__})")
    if isinstance(result, InternalError):
        log.error("mission %s: %s", mission.id, result.detail)
    return result


def _record_result(engine: Engine, mission_id: str, attempt: int, result: _Result) -> RunOutcome:
    now = utcnow()
    with session_scope(engine) as session:
        if isinstance(result, Plan):
            done = repo.finish_succeeded(session, mission_id, attempt, plan=result, now=now)
            outcome = RunOutcome.succeeded
        elif isinstance(result, PlanningCanceled):
            done, outcome = _stopped(session, mission_id, attempt, result.trials, now)
        else:
            trials = _trials_of(session, mission_id, result)
            error = _as_service_error(result)
            done = repo.finish_unsuccessful(
                session,
                mission_id,
                attempt,
                status=MissionStatus.failed,
                trials=trials,
                error=problem_document(error),
                now=now,
            )
            outcome = RunOutcome.failed
    if not done:
        log.warning("mission %s: attempt %d no longer owns the mission", mission_id, attempt)
        return RunOutcome.lost
    log.info("mission %s: attempt %d ended %s", mission_id, attempt, outcome)
    return outcome


def _stopped(
    session: Session,
    mission_id: str,
    attempt: int,
    trials: list[Trial],
    now: datetime,
) -> tuple[bool, RunOutcome]:
    """Canceled by the user, or stopped for a shutdown (the mission goes back to the queue)."""
    if repo.mission_status(session, mission_id) is MissionStatus.canceling:
        done = repo.finish_unsuccessful(
            session,
            mission_id,
            attempt,
            status=MissionStatus.canceled,
            trials=trials,
            error=None,
            now=now,
        )
        return done, RunOutcome.canceled
    return repo.release_mission(session, mission_id, attempt, now=now), RunOutcome.released


def _as_service_error(error: SarplanError) -> SarplanError:
    if isinstance(error, PlanningTimeLimit):
        return PlanningTimeLimitError(error.detail)
    return error


def _trials_of(session: Session, mission_id: str, error: SarplanError) -> list[Trial]:
    """The trials the error carries, else those the heartbeat stored."""
    if isinstance(error, PlanningTimeLimit):
        return error.trials
    return [Trial.model_validate(row.document) for row in repo.list_trials(session, mission_id)]
