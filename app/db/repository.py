"""Every query of the service. Functions take a Session and never commit: the caller owns the
transaction (``session_scope``), so one service call is one transaction.

State changes of a mission are compare-and-set updates: each names the states (and, for a
running mission, the attempt) it may move from, and reports whether it moved. A worker whose
claim or attempt is stale therefore changes nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import sqlalchemy as sa
from sqlalchemy.orm import defer
from sqlmodel import Session, col, select

from app.db.models import (
    ACTIVE,
    Mission,
    MissionStatus,
    PlanRow,
    Profile,
    TrialRow,
)
from app.planner.plan import Plan, Trial

# --- profiles ---------------------------------------------------------------------------------


def list_profiles(session: Session) -> Sequence[Profile]:
    return session.exec(select(Profile).order_by(col(Profile.name))).all()


def get_profile(session: Session, name: str, *, for_update: bool = False) -> Profile | None:
    """The profile ``name``; ``for_update`` locks its row (PostgreSQL) until the transaction ends,
    so a mission that names it and a delete of it cannot interleave."""
    query = select(Profile).where(Profile.name == name)
    if for_update:
        query = query.with_for_update()
    return session.exec(query).first()


def add_profile(session: Session, profile: Profile) -> None:
    session.add(profile)
    session.flush()


def delete_profile(session: Session, profile: Profile) -> None:
    session.delete(profile)
    session.flush()


def profile_in_use(session: Session, name: str) -> bool:
    """Whether a queued, running or canceling mission names the stored profile ``name``."""
    query = (
        select(Mission.id)
        .where(Mission.profile_name == name)
        .where(col(Mission.status).in_([s.value for s in ACTIVE]))
        .limit(1)
    )
    return session.exec(query).first() is not None


# --- missions ---------------------------------------------------------------------------------


def add_mission(session: Session, mission: Mission) -> None:
    session.add(mission)
    session.flush()


def get_mission(session: Session, mission_id: str) -> Mission | None:
    return session.get(Mission, mission_id, populate_existing=True)


def get_mission_by_idempotency_key(session: Session, key: str) -> Mission | None:
    return session.exec(select(Mission).where(Mission.idempotency_key == key)).first()


@dataclass(frozen=True)
class PageKey:
    """Position in the newest-first order of missions: (created_at, id) of the last row seen."""

    created_at: datetime
    id: str


def list_missions(
    session: Session, *, status: MissionStatus | None, limit: int, after: PageKey | None
) -> Sequence[Mission]:
    """Up to ``limit`` missions, newest first, strictly after ``after`` (keyset pagination)."""
    query = select(Mission)
    if status is not None:
        query = query.where(Mission.status == status.value)
    if after is not None:
        query = query.where(
            sa.or_(
                col(Mission.created_at) < after.created_at,
                sa.and_(col(Mission.created_at) == after.created_at, col(Mission.id) < after.id),
            )
        )
    query = query.order_by(col(Mission.created_at).desc(), col(Mission.id).desc()).limit(limit)
    return session.exec(query).all()


def _update_mission(session: Session, *conditions: Any, **values: Any) -> int:
    """UPDATE missions SET values WHERE conditions; the number of rows changed."""
    result = session.execute(sa.update(Mission).where(*conditions).values(**values))
    session.expire_all()
    return int(result.rowcount)  # type: ignore[attr-defined]


def claim_mission(
    session: Session, mission_id: str, *, now: datetime, lease_until: datetime, max_attempts: int
) -> int | None:
    """Compare-and-set ``queued`` (or ``running`` whose lease has expired, i.e. its worker is
    dead) to ``running``; the new attempt number, or None when the mission is not claimable
    (already running, finished, canceled, unknown, or out of attempts)."""
    changed = _update_mission(
        session,
        Mission.id == mission_id,
        col(Mission.attempt) < max_attempts,
        sa.or_(
            col(Mission.status) == MissionStatus.queued.value,
            sa.and_(
                col(Mission.status) == MissionStatus.running.value,
                col(Mission.lease_expires_at) <= now,
            ),
        ),
        status=MissionStatus.running.value,
        attempt=col(Mission.attempt) + 1,
        started_at=now,
        lease_expires_at=lease_until,
        trying_fleet_size=None,
        error=None,
    )
    if changed != 1:
        return None
    mission = get_mission(session, mission_id)
    assert mission is not None
    return mission.attempt


def _owned(mission_id: str, attempt: int) -> tuple[Any, ...]:
    """Conditions for "attempt ``attempt`` still owns this running (or canceling) mission"."""
    return (
        Mission.id == mission_id,
        Mission.attempt == attempt,
        col(Mission.status).in_([MissionStatus.running.value, MissionStatus.canceling.value]),
    )


def mission_status(session: Session, mission_id: str) -> MissionStatus | None:
    status = session.exec(select(Mission.status).where(Mission.id == mission_id)).first()
    return MissionStatus(status) if status is not None else None


def replace_trials(session: Session, mission_id: str, trials: Sequence[Trial]) -> None:
    session.execute(sa.delete(TrialRow).where(col(TrialRow.mission_id) == mission_id))
    for trial in trials:
        session.add(
            TrialRow(
                mission_id=mission_id,
                fleet_size=trial.fleet_size,
                outcome=trial.outcome,
                completion_s=trial.completion_s,
                solve_time_s=trial.solve_time_s,
                document=trial.model_dump(mode="json"),
            )
        )
    session.flush()


def record_progress(
    session: Session,
    mission_id: str,
    attempt: int,
    *,
    trying_fleet_size: int | None,
    trials: Sequence[Trial],
) -> bool:
    """Store the search's progress if ``attempt`` still owns the mission."""
    if not _update_mission(session, *_owned(mission_id, attempt), trying_fleet_size=trying_fleet_size):
        return False
    replace_trials(session, mission_id, trials)
    return True


def finish_succeeded(session: Session, mission_id: str, attempt: int, *, plan: Plan, now: datetime) -> bool:
    """Plan, trials and status in one transaction. A cancel that arrives after the search has
    answered loses: the plan exists, so the mission succeeds."""
    if not _update_mission(
        session,
        *_owned(mission_id, attempt),
        status=MissionStatus.succeeded.value,
        trying_fleet_size=None,
        finished_at=now,
        lease_expires_at=None,
    ):
        return False
    replace_trials(session, mission_id, plan.trials)
    session.add(
        PlanRow(
            mission_id=mission_id,
            status=plan.status,
            feasible=plan.feasible,
            fleet_size=plan.fleet_size,
            completion_s=plan.completion_s,
            explored_fraction=plan.explored_fraction,
            optimal=plan.optimal,
            document=plan.model_dump(mode="json"),
        )
    )
    session.flush()
    return True


def finish_unsuccessful(
    session: Session,
    mission_id: str,
    attempt: int,
    *,
    status: MissionStatus,
    trials: Sequence[Trial],
    error: dict[str, Any] | None,
    now: datetime,
) -> bool:
    """End a run as ``failed`` or ``canceled``, keeping the trials found so far."""
    assert status in (MissionStatus.failed, MissionStatus.canceled)
    if not _update_mission(
        session,
        *_owned(mission_id, attempt),
        status=status.value,
        trying_fleet_size=None,
        error=error,
        finished_at=now,
        lease_expires_at=None,
    ):
        return False
    replace_trials(session, mission_id, trials)
    return True


def release_mission(session: Session, mission_id: str, attempt: int, *, now: datetime) -> bool:
    """Give a running mission back to the queue (the process is shutting down); a mission that
    was being canceled ends canceled instead."""
    if _update_mission(
        session,
        Mission.id == mission_id,
        Mission.attempt == attempt,
        Mission.status == MissionStatus.canceling.value,
        status=MissionStatus.canceled.value,
        trying_fleet_size=None,
        finished_at=now,
        lease_expires_at=None,
    ):
        return True
    return bool(
        _update_mission(
            session,
            Mission.id == mission_id,
            Mission.attempt == attempt,
            Mission.status == MissionStatus.running.value,
            status=MissionStatus.queued.value,
            trying_fleet_size=None,
            lease_expires_at=None,
            # Stopping for a shutdown is not the mission's fault: it keeps its attempts.
            attempt=col(Mission.attempt) - 1,
        )
    )


def request_cancel(session: Session, mission_id: str, *, now: datetime) -> bool:
    """Queued -> canceled at once; running -> canceling (the worker stops at the next trial).
    False when the mission is in neither state."""
    if _update_mission(
        session,
        Mission.id == mission_id,
        Mission.status == MissionStatus.queued.value,
        status=MissionStatus.canceled.value,
        finished_at=now,
    ):
        return True
    return bool(
        _update_mission(
            session,
            Mission.id == mission_id,
            Mission.status == MissionStatus.running.value,
            status=MissionStatus.canceling.value,
        )
    )


def mark_enqueued(session: Session, mission_ids: Sequence[str], *, now: datetime) -> None:
    if mission_ids:
        _update_mission(session, col(Mission.id).in_(list(mission_ids)), enqueued_at=now)


def missions_to_resend(
    session: Session, *, now: datetime, enqueued_before: datetime, max_attempts: int
) -> list[str]:
    """Missions nobody is running: queued ones sent at or before ``enqueued_before`` (or never
    sent), and running ones whose lease expired by ``now`` with attempts left."""
    queued = sa.and_(
        col(Mission.status) == MissionStatus.queued.value,
        sa.or_(col(Mission.enqueued_at).is_(None), col(Mission.enqueued_at) <= enqueued_before),
    )
    orphaned = sa.and_(
        col(Mission.status) == MissionStatus.running.value,
        col(Mission.lease_expires_at) <= now,
        col(Mission.attempt) < max_attempts,
    )
    query = select(Mission.id).where(sa.or_(queued, orphaned)).order_by(col(Mission.created_at))
    return list(session.exec(query).all())


def fail_exhausted(session: Session, *, now: datetime, max_attempts: int, error: dict[str, Any]) -> int:
    """Fail running missions whose lease expired with no attempt left; end expired canceling
    missions as canceled. Returns how many missions were ended."""
    failed = _update_mission(
        session,
        Mission.status == MissionStatus.running.value,
        col(Mission.lease_expires_at) <= now,
        col(Mission.attempt) >= max_attempts,
        status=MissionStatus.failed.value,
        error=error,
        finished_at=now,
        lease_expires_at=None,
        trying_fleet_size=None,
    )
    canceled = _update_mission(
        session,
        Mission.status == MissionStatus.canceling.value,
        col(Mission.lease_expires_at) <= now,
        status=MissionStatus.canceled.value,
        finished_at=now,
        lease_expires_at=None,
        trying_fleet_size=None,
    )
    return failed + canceled


def expire_leases(session: Session, *, now: datetime) -> None:
    """Treat every running or canceling mission as orphaned (embedded mode at start-up: this
    process is the only one that runs missions on its database, and it has just started)."""
    _update_mission(
        session,
        col(Mission.status).in_([MissionStatus.running.value, MissionStatus.canceling.value]),
        lease_expires_at=now,
    )


def get_plan(session: Session, mission_id: str) -> PlanRow | None:
    return session.get(PlanRow, mission_id)


def list_trials(session: Session, mission_id: str) -> Sequence[TrialRow]:
    query = select(TrialRow).where(TrialRow.mission_id == mission_id).order_by(col(TrialRow.fleet_size))
    return session.exec(query).all()


def list_trials_of(session: Session, mission_ids: Sequence[str]) -> dict[str, list[TrialRow]]:
    """Trials of several missions in one query, keyed by mission id, by fleet size."""
    out: dict[str, list[TrialRow]] = {mission_id: [] for mission_id in mission_ids}
    if not mission_ids:
        return out
    query = (
        select(TrialRow)
        .where(col(TrialRow.mission_id).in_(list(mission_ids)))
        .order_by(col(TrialRow.mission_id), col(TrialRow.fleet_size))
    )
    for row in session.exec(query).all():
        out[row.mission_id].append(row)
    return out


def plan_summaries_of(session: Session, mission_ids: Sequence[str]) -> dict[str, PlanRow]:
    """Plans of several missions without their (large) documents, keyed by mission id."""
    if not mission_ids:
        return {}
    query = (
        select(PlanRow).where(col(PlanRow.mission_id).in_(list(mission_ids))).options(defer(PlanRow.document))  # type: ignore[arg-type]
    )
    return {row.mission_id: row for row in session.exec(query).all()}
