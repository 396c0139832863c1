"""Running one mission: the body of the Celery task and of the embedded pool's jobs.

claim (compare-and-set) -> plan with progress after each trial -> plan, trials and status in one
transaction. Every outcome is written to the database; nothing is returned through the queue.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from datetime import timedelta
from enum import StrEnum

from sqlalchemy.engine import Engine

from app.config import Settings
from app.db import repository as repo
from app.db.engine import session_scope
from app.db.models import MissionStatus, utcnow
from app.planner import (
    PlanningCanceled,
    SarplanError,
    Scenario,
    SearchProgress,
    Trial,
    parse_profile,
    parse_scenario,
    plan_mission,
)
from app.services.errors import (
    InternalError,
    PlanningTimeLimitError,
    problem_document,
)

log = logging.getLogger(__name__)

# How often should_stop may look at the database; the planner asks between trials and before
# each solve, which can be many times a second when counting bounds rule fleet sizes out.
_STATUS_POLL_S = 0.5


class RunOutcome(StrEnum):
    skipped = "skipped"  # not claimable: already running, finished, canceled or unknown
    succeeded = "succeeded"
    failed = "failed"
    canceled = "canceled"
    released = "released"  # stopped for a shutdown and put back in the queue
    lost = "lost"  # another attempt took the mission over meanwhile


def run_mission(
    engine: Engine,
    mission_id: str,
    settings: Settings,
    *,
    shutdown: threading.Event | None = None,
    time_limit_errors: tuple[type[BaseException], ...] = (),
) -> RunOutcome:
    """Claim mission ``mission_id`` and plan it. A second delivery of the same mission, while it
    runs or after it finished, changes nothing and returns ``skipped``.

    ``shutdown`` (embedded pool) stops the search at the next trial and requeues the mission;
    ``time_limit_errors`` are the exceptions the host raises at its soft time limit (Celery's
    SoftTimeLimitExceeded), reported as a planning time limit rather than an internal error.
    """
    now = utcnow()
    with session_scope(engine) as session:
        attempt = repo.claim_mission(
            session,
            mission_id,
            now=now,
            lease_until=now + timedelta(seconds=settings.lease_s),
            max_attempts=settings.max_attempts,
        )
        mission = repo.get_mission(session, mission_id) if attempt is not None else None
    if attempt is None or mission is None:
        log.info("mission %s is not claimable; this delivery does nothing", mission_id)
        return RunOutcome.skipped
    log.info("mission %s: attempt %d started", mission_id, attempt)

    deadline = time.monotonic() + settings.mission_time_limit_s
    stop = _StopCheck(engine, mission_id, deadline, shutdown)

    def on_progress(progress: SearchProgress) -> None:
        with session_scope(engine) as session:
            repo.record_progress(
                session,
                mission_id,
                attempt,
                trying_fleet_size=progress.trying_fleet_size,
                trials=progress.trials,
            )

    try:
        scenario = capped(parse_scenario(mission.scenario), settings)
        profile = parse_profile(mission.profile)
        plan = plan_mission(
            scenario,
            profiles={profile.name: profile},
            limits=settings.planner_limits,
            on_progress=on_progress,
            should_stop=stop,
        )
    except PlanningCanceled as exc:
        return _stopped(engine, mission_id, attempt, exc.trials, stop)
    except time_limit_errors:
        limit = PlanningTimeLimitError(
            f"the task's soft time limit ({settings.task_soft_time_limit_s:g} s) was reached"
        )
        return _fail(engine, mission_id, attempt, limit, _trials_so_far(engine, mission_id))
    except SarplanError as exc:
        return _fail(engine, mission_id, attempt, exc, _trials_so_far(engine, mission_id))
    except Exception as exc:
        log.exception("mission %s: planning crashed", mission_id)
        crash = InternalError(f"planning failed unexpectedly ({type(exc).__name__})")
        return _fail(engine, mission_id, attempt, crash, _trials_so_far(engine, mission_id))

    with session_scope(engine) as session:
        done = repo.finish_succeeded(session, mission_id, attempt, plan=plan, now=utcnow())
    if not done:
        log.warning("mission %s: attempt %d no longer owns the mission", mission_id, attempt)
        return RunOutcome.lost
    log.info("mission %s succeeded: fleet size %s", mission_id, plan.fleet_size)
    return RunOutcome.succeeded


def capped(scenario: Scenario, settings: Settings) -> Scenario:
    """The scenario with its per-trial solver limit at most the service's (the time limits
    of the task are derived from it)."""
    limit = min(scenario.solver.time_limit_s, settings.solver_time_limit_s)
    solver = scenario.solver.model_copy(update={"time_limit_s": limit})
    return scenario.model_copy(update={"solver": solver})


class _StopCheck:
    """``should_stop`` for the planner: a cancel request, a shutdown, or the budget spent."""

    def __init__(
        self,
        engine: Engine,
        mission_id: str,
        deadline: float,
        shutdown: threading.Event | None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._engine = engine
        self._mission_id = mission_id
        self._deadline = deadline
        self._shutdown = shutdown
        self._clock = clock
        self._next_poll = 0.0
        self.cancel_requested = False
        self.out_of_time = False

    @property
    def shutting_down(self) -> bool:
        return self._shutdown is not None and self._shutdown.is_set()

    def __call__(self) -> bool:
        now = self._clock()
        if now >= self._deadline:
            self.out_of_time = True
        if now >= self._next_poll:
            self._next_poll = now + _STATUS_POLL_S
            with session_scope(self._engine) as session:
                status = repo.mission_status(session, self._mission_id)
            self.cancel_requested = status is not MissionStatus.running
        return self.cancel_requested or self.out_of_time or self.shutting_down


def _stopped(
    engine: Engine, mission_id: str, attempt: int, trials: list[Trial], stop: _StopCheck
) -> RunOutcome:
    now = utcnow()
    with session_scope(engine) as session:
        if stop.cancel_requested:
            done = repo.finish_unsuccessful(
                session,
                mission_id,
                attempt,
                status=MissionStatus.canceled,
                trials=trials,
                error=None,
                now=now,
            )
            outcome = RunOutcome.canceled
        elif stop.out_of_time:
            error = PlanningTimeLimitError("the mission's planning time budget was used up")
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
        else:
            done = repo.release_mission(session, mission_id, attempt, now=now)
            outcome = RunOutcome.released
    log.info("mission %s: search stopped (%s)", mission_id, outcome)
    return outcome if done else RunOutcome.lost


def _trials_so_far(engine: Engine, mission_id: str) -> list[Trial]:
    with session_scope(engine) as session:
        rows = repo.list_trials(session, mission_id)
        return [Trial.model_validate(row.document) for row in rows]


def _fail(
    engine: Engine, mission_id: str, attempt: int, error: SarplanError, trials: list[Trial]
) -> RunOutcome:
    with session_scope(engine) as session:
        done = repo.finish_unsuccessful(
            session,
            mission_id,
            attempt,
            status=MissionStatus.failed,
            trials=trials,
            error=problem_document(error),
            now=utcnow(),
        )
    log.info("mission %s failed: %s", mission_id, error.detail)
    return RunOutcome.failed if done else RunOutcome.lost
