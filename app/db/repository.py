"""Every query of the service. Functions take a Session and never commit: the caller owns the
transaction (``session_scope``), so one service call is one transaction.

State changes of a mission are compare-and-set updates: each names the states (and, for a
running mission, the attempt) it may move from, and reports whether it moved. A worker whose
claim or attempt is stale therefore changes nothing.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import sqlalchemy as sa
from sqlalchemy.orm import defer
from sqlmodel import Session, col, select

from app.db.models import (
    ACTIVE,
    SHARED_TENANT,
    ApiKey,
    AttemptRow,
    Mission,
    MissionStatus,
    PlanRow,
    Profile,
    RenderedDocument,
    Study,
    Tenant,
    TrialRow,
)
from app.planner.types.plan import BestSoFar, Plan, Trial

# --- tenants and keys ------------------------------------------------------------------------


def ensure_tenant(session: Session, name: str, *, now: datetime) -> None:
    """Create the tenant ``name`` unless it exists."""
    if session.get(Tenant, name) is None:
        session.add(Tenant(name=name, created_at=now))
        session.flush()


def lock_tenant(session: Session, name: str) -> None:
    """Lock the tenant's row until the transaction ends (PostgreSQL; SQLite's write lock already
    serialises writers), so that checking a tenant's quota and inserting a mission is atomic."""
    session.exec(select(Tenant.name).where(Tenant.name == name).with_for_update()).first()


def add_key(session: Session, key: ApiKey) -> ApiKey:
    session.add(key)
    session.flush()
    return key


def list_keys(session: Session, tenant: str | None = None) -> Sequence[ApiKey]:
    """Every key (or the tenant's), oldest first."""
    query = select(ApiKey).order_by(col(ApiKey.id))
    if tenant is not None:
        query = query.where(ApiKey.tenant == tenant)
    return session.exec(query).all()


def get_key_by_prefix(session: Session, prefix: str) -> ApiKey | None:
    return session.exec(select(ApiKey).where(ApiKey.prefix == prefix)).first()


def revoke_key(session: Session, key_id: int, tenant: str | None, *, now: datetime) -> ApiKey | None:
    """Revoke key ``key_id`` (a second revoke keeps the first time); None if there is no such key
    (in ``tenant``, when given)."""
    key = session.get(ApiKey, key_id)
    if key is None or (tenant is not None and key.tenant != tenant):
        return None
    if key.revoked_at is None:
        key.revoked_at = now
        session.add(key)
        session.flush()
    return key


def any_active_key(session: Session) -> bool:
    query = select(ApiKey.id).where(col(ApiKey.revoked_at).is_(None)).limit(1)
    return session.exec(query).first() is not None


# --- profiles ---------------------------------------------------------------------------------


def _visible_to(tenant: str) -> Any:
    return col(Profile.tenant).in_([tenant, SHARED_TENANT])


def list_profiles(session: Session, tenant: str) -> Sequence[Profile]:
    """The shared built-in profiles and the tenant's own, by name."""
    query = select(Profile).where(_visible_to(tenant)).order_by(col(Profile.name), col(Profile.tenant))
    return session.exec(query).all()


def get_profile(session: Session, tenant: str, name: str, *, for_update: bool = False) -> Profile | None:
    """The profile ``name`` as the tenant sees it (its own or a built-in one); ``for_update``
    locks its row (PostgreSQL) until the transaction ends, so a mission that names it and a
    delete of it cannot interleave."""
    query = select(Profile).where(_visible_to(tenant), Profile.name == name)
    if for_update:
        query = query.with_for_update()
    return session.exec(query).first()


def add_profile(session: Session, profile: Profile) -> None:
    session.add(profile)
    session.flush()


def delete_profile(session: Session, profile: Profile) -> None:
    session.delete(profile)
    session.flush()


def profile_in_use(session: Session, tenant: str, name: str) -> bool:
    """Whether a queued, running or canceling mission of the tenant names its profile ``name``
    (as its one profile, or as an entry of its mixed fleet)."""
    active = col(Mission.status).in_([s.value for s in ACTIVE])
    query = select(Mission.id).where(Mission.tenant == tenant, Mission.profile_name == name).where(active)
    if session.exec(query.limit(1)).first() is not None:
        return True
    # Mixed fleets list their stored profiles in a JSON column; the tenant's active missions are
    # few (tenant_max_active_missions), so they are read and looked through.
    mixed = select(Mission.profile_names).where(
        Mission.tenant == tenant, col(Mission.profile_names).is_not(None), active
    )
    return any(name in (names or []) for names in session.exec(mixed))


# --- missions ---------------------------------------------------------------------------------


def add_mission(session: Session, mission: Mission) -> None:
    session.add(mission)
    session.flush()


def get_mission(session: Session, mission_id: str) -> Mission | None:
    return session.get(Mission, mission_id, populate_existing=True)


_SUMMARY_ONLY = (defer(Mission.scenario), defer(Mission.replan))  # type: ignore[arg-type]
"""Status reads and listings: what their status documents show, not the documents they were planned from."""


def get_tenant_mission(session: Session, tenant: str, mission_id: str) -> Mission | None:
    """The tenant's mission ``mission_id`` without its scenario document or field report (status
    reads; either is loaded when it is asked for)."""
    query = (
        select(Mission)
        .where(Mission.id == mission_id, Mission.tenant == tenant)
        .options(*_SUMMARY_ONLY)
        .execution_options(populate_existing=True)
    )
    return session.exec(query).first()


def get_mission_by_idempotency_key(session: Session, tenant: str, key: str) -> Mission | None:
    query = select(Mission).where(Mission.tenant == tenant, Mission.idempotency_key == key)
    return session.exec(query).first()


def count_active_missions(session: Session, tenant: str) -> int:
    """Queued, running and canceling missions of the tenant, study points left out (studies have
    their own quota: :func:`count_active_studies`)."""
    query = (
        select(sa.func.count())
        .select_from(Mission)
        .where(
            Mission.tenant == tenant,
            col(Mission.status).in_([s.value for s in ACTIVE]),
            col(Mission.study_id).is_(None),
        )
    )
    return int(session.exec(query).one())


@dataclass(frozen=True)
class PageKey:
    """Position in the newest-first order of missions: (created_at, id) of the last row seen."""

    created_at: datetime
    id: str


def _after(created_at: Any, id_: Any, after: PageKey) -> Any:
    """Strictly after ``after`` in the newest-first (created_at, id) order."""
    return sa.or_(created_at < after.created_at, sa.and_(created_at == after.created_at, id_ < after.id))


def list_missions(
    session: Session,
    tenant: str,
    *,
    status: MissionStatus | None,
    limit: int,
    after: PageKey | None,
    study_id: str | None = None,
) -> Sequence[Mission]:
    """Up to ``limit`` of the tenant's missions, newest first, strictly after ``after`` (keyset
    pagination), without their scenario documents or field reports: the points of study
    ``study_id``, or (None) the missions that are no study's point."""
    query = select(Mission).where(Mission.tenant == tenant).options(*_SUMMARY_ONLY)
    query = query.where(col(Mission.study_id).is_(None) if study_id is None else Mission.study_id == study_id)
    if status is not None:
        query = query.where(Mission.status == status.value)
    if after is not None:
        query = query.where(_after(col(Mission.created_at), col(Mission.id), after))
    query = query.order_by(col(Mission.created_at).desc(), col(Mission.id).desc()).limit(limit)
    return session.exec(query).all()


def _update_mission(session: Session, *conditions: Any, **values: Any) -> int:
    """UPDATE missions SET values WHERE conditions; the number of rows changed."""
    result = session.execute(sa.update(Mission).where(*conditions).values(**values))
    session.expire_all()
    return int(result.rowcount)  # type: ignore[attr-defined]


def claim_mission(
    session: Session,
    mission_id: str,
    *,
    now: datetime,
    lease_until: datetime,
    max_attempts: int,
    worker: str,
) -> int | None:
    """Compare-and-set ``queued`` to ``running`` for process ``worker``; the new attempt number,
    or None when the mission is not claimable (running, finished, canceled, unknown, or out of
    attempts). Only ``queued`` is claimable: a running mission whose lease expired is given back
    to the queue by a reconciler (:func:`requeue_expired`), never taken over by a delivery.
    Deliveries claim through :func:`app.db.fair_share.claim_next`, which picks the mission."""
    changed = _update_mission(
        session,
        Mission.id == mission_id,
        col(Mission.attempt) < max_attempts,
        col(Mission.status) == MissionStatus.queued.value,
        status=MissionStatus.running.value,
        attempt=col(Mission.attempt) + 1,
        started_at=now,
        heartbeat_at=now,
        lease_expires_at=lease_until,
        worker=worker,
        release_requested=False,
        trying_fleet_size=None,
        best_so_far=None,
        error=None,
    )
    if changed != 1:
        return None
    mission = get_mission(session, mission_id)
    assert mission is not None
    session.add(
        AttemptRow(
            mission_id=mission_id, attempt=mission.attempt, worker=worker, claimed_at=now, heartbeat_at=now
        )
    )
    # The fair share's round robin (app/db/fair_share.py) serves next the tenant served longest ago.
    session.execute(sa.update(Tenant).where(col(Tenant.name) == mission.tenant).values(served_at=now))
    session.flush()
    return mission.attempt


def _owned(mission_id: str, attempt: int) -> tuple[Any, ...]:
    """Conditions for "attempt ``attempt`` still owns this running (or canceling) mission"."""
    return (
        Mission.id == mission_id,
        Mission.attempt == attempt,
        col(Mission.status).in_([MissionStatus.running.value, MissionStatus.canceling.value]),
    )


@dataclass(frozen=True)
class Ownership:
    """What a running attempt learns from its heartbeat."""

    status: MissionStatus
    release_requested: bool


def heartbeat(
    session: Session, mission_id: str, attempt: int, *, now: datetime, lease_until: datetime
) -> Ownership | None:
    """Renew the lease of attempt ``attempt``; None when it no longer owns the mission."""
    if not _update_mission(
        session, *_owned(mission_id, attempt), heartbeat_at=now, lease_expires_at=lease_until
    ):
        return None
    _update_open_run(session, mission_id, attempt, heartbeat_at=now)
    return owner_view(session, mission_id, attempt)


def owner_view(session: Session, mission_id: str, attempt: int) -> Ownership | None:
    """Status and release flag as attempt ``attempt`` sees them (None: no longer its mission)."""
    row = session.exec(
        select(Mission.status, Mission.release_requested).where(*_owned(mission_id, attempt))
    ).first()
    if row is None:
        return None
    return Ownership(MissionStatus(row[0]), bool(row[1]))


def _update_open_run(session: Session, mission_id: str, attempt: int, **values: Any) -> None:
    """Update the open log row of this attempt (a released attempt's number is used again by
    the next claim, so the open row is the one without an outcome)."""
    session.execute(
        sa.update(AttemptRow)
        .where(
            col(AttemptRow.mission_id) == mission_id,
            col(AttemptRow.attempt) == attempt,
            col(AttemptRow.outcome).is_(None),
        )
        .values(**values)
    )


def _close_run(session: Session, mission_id: str, attempt: int, outcome: str, now: datetime) -> None:
    """The run ended here, seen by its own process (a run found dead has only an outcome)."""
    _update_open_run(session, mission_id, attempt, finished_at=now, heartbeat_at=now, outcome=outcome)


def list_attempts(session: Session, mission_id: str) -> Sequence[AttemptRow]:
    query = select(AttemptRow).where(AttemptRow.mission_id == mission_id).order_by(col(AttemptRow.id))
    return session.exec(query).all()


def ping(session: Session) -> None:
    """One round trip to the database."""
    session.execute(sa.text("SELECT 1"))


def mission_status(session: Session, mission_id: str) -> MissionStatus | None:
    status = session.exec(select(Mission.status).where(Mission.id == mission_id)).first()
    return MissionStatus(status) if status is not None else None


def replace_trials(session: Session, mission_id: str, trials: Sequence[Trial]) -> None:
    session.execute(sa.delete(TrialRow).where(col(TrialRow.mission_id) == mission_id))
    for seq, trial in enumerate(trials):
        session.add(
            TrialRow(
                mission_id=mission_id,
                seq=seq,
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
    best: BestSoFar | None = None,
) -> bool:
    """Store the search's progress if ``attempt`` still owns the mission."""
    best_doc = best.model_dump(mode="json") if best is not None else None
    owned = _owned(mission_id, attempt)
    if not _update_mission(session, *owned, trying_fleet_size=trying_fleet_size, best_so_far=best_doc):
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
        best_so_far=None,
        finished_at=now,
        lease_expires_at=None,
    ):
        return False
    _close_run(session, mission_id, attempt, "succeeded", now)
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
        best_so_far=None,
        error=error,
        finished_at=now,
        lease_expires_at=None,
    ):
        return False
    _close_run(session, mission_id, attempt, status.value, now)
    replace_trials(session, mission_id, trials)
    return True


def release_mission(session: Session, mission_id: str, attempt: int, *, now: datetime) -> bool:
    """Give a running mission back to the queue (its process is shutting down); a mission that
    was being canceled ends canceled instead. The released attempt does not count against
    ``max_attempts``: stopping for a shutdown is not the mission's fault."""
    if _update_mission(
        session,
        Mission.id == mission_id,
        Mission.attempt == attempt,
        Mission.status == MissionStatus.canceling.value,
        status=MissionStatus.canceled.value,
        trying_fleet_size=None,
        best_so_far=None,
        finished_at=now,
        lease_expires_at=None,
    ):
        _close_run(session, mission_id, attempt, "canceled", now)
        return True
    if not _update_mission(
        session,
        Mission.id == mission_id,
        Mission.attempt == attempt,
        Mission.status == MissionStatus.running.value,
        status=MissionStatus.queued.value,
        trying_fleet_size=None,
        best_so_far=None,
        lease_expires_at=None,
        worker=None,
        release_requested=False,
        enqueued_at=None,
        attempt=col(Mission.attempt) - 1,
    ):
        return False
    _close_run(session, mission_id, attempt, "released", now)
    return True


def request_release(session: Session, *, workers: Collection[str]) -> int:
    """Ask every running mission whose process is exactly one of ``workers`` ("<node>:<pid>") to
    give itself back (that worker is shutting down); the number of missions asked. Exact names,
    never a prefix: another worker's name may begin with this one's."""
    if not workers:
        return 0
    return _update_mission(
        session,
        col(Mission.status) == MissionStatus.running.value,
        col(Mission.worker).in_(sorted(workers)),
        release_requested=True,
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


def queued_not_sent_since(session: Session, *, sent_before: datetime) -> list[tuple[str, datetime | None]]:
    """Queued missions never sent or last sent at or before ``sent_before``, oldest first, with
    the ``enqueued_at`` they had (for :func:`take_for_send`)."""
    query = (
        select(Mission.id, Mission.enqueued_at)
        .where(
            col(Mission.status) == MissionStatus.queued.value,
            sa.or_(col(Mission.enqueued_at).is_(None), col(Mission.enqueued_at) <= sent_before),
        )
        .order_by(col(Mission.created_at))
    )
    return [(row[0], row[1]) for row in session.exec(query).all()]


def count_claimable(session: Session, *, max_attempts: int) -> int:
    """Queued missions a delivery may claim, of every tenant (each needs one send waiting; see
    the reconciler)."""
    query = (
        select(sa.func.count())
        .select_from(Mission)
        .where(col(Mission.status) == MissionStatus.queued.value, col(Mission.attempt) < max_attempts)
    )
    return int(session.exec(query).one())


def take_for_send(session: Session, mission_id: str, *, seen: datetime | None, now: datetime) -> bool:
    """Compare-and-set the send time of a queued mission from ``seen`` to ``now``: of several
    reconcilers that saw the same orphan, one wins and sends it."""
    same = col(Mission.enqueued_at).is_(None) if seen is None else col(Mission.enqueued_at) == seen
    return bool(
        _update_mission(
            session,
            Mission.id == mission_id,
            col(Mission.status) == MissionStatus.queued.value,
            same,
            enqueued_at=now,
        )
    )


def untake_for_send(session: Session, mission_id: str, *, taken: datetime) -> None:
    """The send after :func:`take_for_send` failed: make the mission due at the next round."""
    _update_mission(
        session,
        Mission.id == mission_id,
        col(Mission.status) == MissionStatus.queued.value,
        col(Mission.enqueued_at) == taken,
        enqueued_at=None,
    )


def requeue_expired(session: Session, *, now: datetime, max_attempts: int) -> list[str]:
    """Running missions whose lease expired (their process died or stalled) with attempts left go
    back to ``queued``, due for sending at once; their ids."""
    expired = (
        select(Mission.id, Mission.attempt)
        .where(
            col(Mission.status) == MissionStatus.running.value,
            col(Mission.lease_expires_at) <= now,
            col(Mission.attempt) < max_attempts,
        )
        .order_by(col(Mission.created_at))
    )
    ids = []
    for mission_id, attempt in session.exec(expired).all():
        if _update_mission(
            session,
            Mission.id == mission_id,
            Mission.attempt == attempt,
            col(Mission.status) == MissionStatus.running.value,
            col(Mission.lease_expires_at) <= now,
            status=MissionStatus.queued.value,
            trying_fleet_size=None,
            best_so_far=None,
            lease_expires_at=None,
            worker=None,
            release_requested=False,
            enqueued_at=None,
        ):
            _update_open_run(session, mission_id, attempt, outcome="lost")
            ids.append(mission_id)
    return ids


def fail_exhausted(session: Session, *, now: datetime, max_attempts: int, error: dict[str, Any]) -> int:
    """Fail running missions whose lease expired with no attempt left; end expired canceling
    missions as canceled. Returns how many missions were ended."""
    ended = 0
    stale = col(Mission.lease_expires_at) <= now
    for status, condition in (
        (MissionStatus.running, col(Mission.attempt) >= max_attempts),
        (MissionStatus.canceling, sa.true()),
    ):
        rows = session.exec(
            select(Mission.id, Mission.attempt).where(col(Mission.status) == status.value, stale, condition)
        ).all()
        final = MissionStatus.failed if status is MissionStatus.running else MissionStatus.canceled
        for mission_id, attempt in rows:
            if _update_mission(
                session,
                Mission.id == mission_id,
                Mission.attempt == attempt,
                col(Mission.status) == status.value,
                stale,
                status=final.value,
                error=error if final is MissionStatus.failed else None,
                finished_at=now,
                lease_expires_at=None,
                trying_fleet_size=None,
                best_so_far=None,
            ):
                _update_open_run(session, mission_id, attempt, outcome="lost")
                ended += 1
    return ended


def list_replans(session: Session, tenant: str, parent_id: str) -> Sequence[Mission]:
    """The tenant's replans of ``parent_id``, oldest first, without their scenario documents."""
    query = (
        select(Mission)
        .where(Mission.tenant == tenant, Mission.parent_id == parent_id)
        .options(*_SUMMARY_ONLY)
        .order_by(col(Mission.created_at), col(Mission.id))
    )
    return session.exec(query).all()


def get_plan(session: Session, mission_id: str) -> PlanRow | None:
    return session.get(PlanRow, mission_id)


def get_plan_summary(session: Session, mission_id: str) -> PlanRow | None:
    """The plan's summary columns; its document is not loaded."""
    return plan_summaries_of(session, [mission_id]).get(mission_id)


def list_trials(session: Session, mission_id: str) -> Sequence[TrialRow]:
    query = select(TrialRow).where(TrialRow.mission_id == mission_id).order_by(col(TrialRow.seq))
    return session.exec(query).all()


def list_trials_of(session: Session, mission_ids: Sequence[str]) -> dict[str, list[TrialRow]]:
    """Trials of several missions in one query, keyed by mission id, in the search's order."""
    out: dict[str, list[TrialRow]] = {mission_id: [] for mission_id in mission_ids}
    if not mission_ids:
        return out
    query = (
        select(TrialRow)
        .where(col(TrialRow.mission_id).in_(list(mission_ids)))
        .order_by(col(TrialRow.mission_id), col(TrialRow.seq))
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


# --- rendered documents ----------------------------------------------------------------------


@dataclass(frozen=True)
class RenderedTag:
    """What a conditional request needs of a stored document: its validator and headers, no bytes."""

    coding: str
    etag: str
    media_type: str
    filename: str | None
    size_bytes: int


def rendered_tags(session: Session, tenant: str, mission_id: str, name: str) -> dict[str, RenderedTag]:
    """The stored codings of document ``name`` of the tenant's mission, without their content
    (empty when it is not stored yet, or the mission is another tenant's)."""
    query = (
        sa.select(
            col(RenderedDocument.coding),
            col(RenderedDocument.etag),
            col(RenderedDocument.media_type),
            col(RenderedDocument.filename),
            col(RenderedDocument.size_bytes),
        )
        .join(Mission, col(Mission.id) == col(RenderedDocument.mission_id))
        .where(
            col(Mission.tenant) == tenant,
            col(RenderedDocument.mission_id) == mission_id,
            col(RenderedDocument.name) == name,
        )
    )
    return {
        row[0]: RenderedTag(row[0], row[1], row[2], row[3], int(row[4]))
        for row in session.execute(query).all()
    }


def rendered_content(session: Session, mission_id: str, name: str, coding: str) -> bytes | None:
    """The bytes of a stored document (the caller checked its tenant with :func:`rendered_tag`)."""
    query = select(RenderedDocument.content).where(
        RenderedDocument.mission_id == mission_id,
        RenderedDocument.name == name,
        RenderedDocument.coding == coding,
    )
    content = session.exec(query).first()
    return None if content is None else bytes(content)


def add_rendered(session: Session, documents: Sequence[RenderedDocument]) -> None:
    """Store rendered documents; one another process stored first is kept (same plan, same
    bytes), so two processes rendering at once are harmless."""
    for document in documents:
        query = select(RenderedDocument.etag).where(
            RenderedDocument.mission_id == document.mission_id,
            RenderedDocument.name == document.name,
            RenderedDocument.coding == document.coding,
        )
        if session.exec(query).first() is not None:
            continue
        try:
            with session.begin_nested():
                session.add(document)
        except sa.exc.IntegrityError:
            continue  # stored by another process between the check and the insert
    session.flush()


# --- studies ----------------------------------------------------------------------------------


def add_study(session: Session, study: Study, points: Sequence[Mission]) -> None:
    """The study and its point missions, in the caller's transaction."""
    session.add(study)
    session.flush()
    session.add_all(points)
    session.flush()


def get_tenant_study(session: Session, tenant: str, study_id: str) -> Study | None:
    query = (
        select(Study)
        .where(Study.id == study_id, Study.tenant == tenant)
        .execution_options(populate_existing=True)
    )
    return session.exec(query).first()


def get_study_by_idempotency_key(session: Session, tenant: str, key: str) -> Study | None:
    return session.exec(select(Study).where(Study.tenant == tenant, Study.idempotency_key == key)).first()


def count_active_studies(session: Session, tenant: str) -> int:
    """Studies of the tenant with a queued, running or canceling point."""
    query = select(sa.func.count(sa.distinct(col(Mission.study_id)))).where(
        Mission.tenant == tenant,
        col(Mission.study_id).is_not(None),
        col(Mission.status).in_([s.value for s in ACTIVE]),
    )
    return int(session.exec(query).one())


def list_studies(session: Session, tenant: str, *, limit: int, after: PageKey | None) -> Sequence[Study]:
    """Up to ``limit`` of the tenant's studies, newest first, strictly after ``after``, without
    their requests (a base scenario each; see :func:`studies_asking_curves`)."""
    query = select(Study).where(Study.tenant == tenant).options(defer(Study.request))  # type: ignore[arg-type]
    if after is not None:
        query = query.where(_after(col(Study.created_at), col(Study.id), after))
    query = query.order_by(col(Study.created_at).desc(), col(Study.id).desc()).limit(limit)
    return session.exec(query).all()


def studies_asking_curves(session: Session, study_ids: Sequence[str]) -> set[str]:
    """Which of these studies ask for coverage curves (read inside the database, a JSON path)."""
    if not study_ids:
        return set()
    query = select(col(Study.id), col(Study.request)["curves"]).where(col(Study.id).in_(list(study_ids)))
    return {row[0] for row in session.exec(query).all() if row[1] is not None}


def study_points(session: Session, study_id: str) -> Sequence[Mission]:
    """The study's point missions in grid order, without their scenario documents."""
    query = (
        select(Mission)
        .where(Mission.study_id == study_id)
        .options(defer(Mission.scenario))  # type: ignore[arg-type]
        .order_by(col(Mission.study_index))
        .execution_options(populate_existing=True)
    )
    return session.exec(query).all()


@dataclass(frozen=True)
class PointCounts:
    """How the points of one study stand: missions per status, and the last to finish."""

    by_status: dict[str, int]
    last_finished_at: datetime | None


def point_counts_of(session: Session, study_ids: Sequence[str]) -> dict[str, PointCounts]:
    """Per study: its points per status, in one query."""
    out: dict[str, PointCounts] = {}
    if not study_ids:
        return out
    query = (
        select(Mission.study_id, Mission.status, sa.func.count(), sa.func.max(Mission.finished_at))
        .where(col(Mission.study_id).in_(list(study_ids)))
        .group_by(col(Mission.study_id), col(Mission.status))
    )
    rows: dict[str, list[tuple[str, int, Any]]] = {}
    for study_id, status, count, finished in session.exec(query).all():
        rows.setdefault(str(study_id), []).append((status, int(count), finished))
    for study_id, entries in rows.items():
        finished_times = [f for _, _, f in entries if f is not None]
        last = max(finished_times) if finished_times else None
        if isinstance(last, str):  # SQLite's max() of a datetime column comes back as text
            last = datetime.fromisoformat(last)
        if last is not None and last.tzinfo is None:
            last = last.replace(tzinfo=UTC)
        out[study_id] = PointCounts({status: count for status, count, _ in entries}, last)
    return out


def plan_fields_of(
    session: Session, mission_ids: Sequence[str], fields: Sequence[str]
) -> dict[str, dict[str, Any]]:
    """Some top-level fields of several missions' plan documents, read inside the database
    (JSON paths), so that a study's table never loads whole plans (paths and batteries)."""
    if not mission_ids:
        return {}
    columns = [col(PlanRow.document)[field].label(field) for field in fields]
    query = select(col(PlanRow.mission_id), *columns).where(col(PlanRow.mission_id).in_(list(mission_ids)))
    return {row[0]: dict(zip(fields, row[1:], strict=True)) for row in session.exec(query).all()}


def cancel_study(session: Session, study: Study, *, now: datetime) -> None:
    """Ask every unfinished point of the study to stop (queued ones end canceled now, running ones
    become canceling) and record the study's cancel."""
    if study.canceled_at is None:
        study.canceled_at = now
        session.add(study)
    active = select(Mission.id).where(
        Mission.study_id == study.id, col(Mission.status).in_([s.value for s in ACTIVE])
    )
    for mission_id in session.exec(active).all():
        request_cancel(session, mission_id, now=now)
    session.flush()
