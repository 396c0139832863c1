"""Which queued mission a free planner takes: the fair share between tenants.

A delivery (a Celery message, an embedded queue entry) is a doorbell: "a planner is free". The
process that receives it claims, by one compare-and-set, the mission this policy picks now, not
necessarily the one the message names:

1. the tenant with the fewest missions running now (``running`` or ``canceling``: both hold a
   planner) among the tenants with a queued mission;
2. of those, the tenant served least recently (``tenants.served_at``, the last claim of one of
   its missions; never served first), then the tenant's name;
3. the tenant's oldest queued mission (``created_at``, then ``id``).

So planners go round the tenants that wait, one mission each, and a tenant with many missions
running gives way to one with none; within a tenant missions run first in, first out. Study
points are missions of their tenant like any other. The pick is one query whose cost grows with
the number of tenants, not of queued missions: per tenant one probe of the partial index of
queued missions ``ix_missions_queued_tenant_created_at_id``, and its running missions counted
in the index on tenant and status.

Concurrent claimers may pick the same mission; the compare-and-set lets one of them have it and
the others pick again. A claimer only loses when another one won, so the claims always progress
(no livelock), and a mission is never claimed twice.
"""

from __future__ import annotations

from datetime import datetime

import sqlalchemy as sa
from sqlmodel import Session, col, select
from sqlmodel.sql.expression import SelectOfScalar

from app.db import repository as repo
from app.db.models import Mission, MissionStatus, Tenant

_HOLDING_A_PLANNER = (MissionStatus.running.value, MissionStatus.canceling.value)


def next_mission(session: Session, *, max_attempts: int) -> str | None:
    """The id of the queued mission the policy gives the next free planner, or None."""
    picked = session.exec(pick_query(max_attempts=max_attempts)).first()
    return str(picked) if picked is not None else None


def pick_query(*, max_attempts: int) -> SelectOfScalar[str]:
    """The policy as one SELECT: the picked mission's id (no row when nothing is queued).

    Per tenant, its oldest queued mission is one probe of the partial index
    ``ix_missions_queued_tenant_created_at_id`` (queued missions only, in claim order) and its
    running missions are counted in ``ix_missions_tenant_status_created_at``: the cost grows
    with the number of tenants and of running missions, not with the length of the queues or
    of the tenants' history. The statuses are written into the SQL, not bound, so that SQLite
    sees that the partial index applies."""
    queued = col(Mission.status) == sa.literal(MissionStatus.queued.value, literal_execute=True)
    oldest = (
        select(Mission.id)
        .where(col(Mission.tenant) == col(Tenant.name), queued, col(Mission.attempt) < max_attempts)
        .order_by(col(Mission.created_at), col(Mission.id))
        .limit(1)
        .correlate(Tenant)
        .scalar_subquery()
    )
    holding = col(Mission.status).in_(
        [sa.literal(status, literal_execute=True) for status in _HOLDING_A_PLANNER]
    )
    running = (
        select(sa.func.count())
        .select_from(Mission)
        .where(col(Mission.tenant) == col(Tenant.name), holding)
        .correlate(Tenant)
        .scalar_subquery()
    )
    waiting = select(
        col(Tenant.name).label("tenant"),
        col(Tenant.served_at).label("served_at"),
        oldest.label("oldest"),
        running.label("running"),
    ).subquery("waiting")
    query = (
        select(waiting.c.oldest)
        .where(waiting.c.oldest.is_not(None))
        .order_by(waiting.c.running, waiting.c.served_at.asc().nulls_first(), waiting.c.tenant)
        .limit(1)
    )
    return query


def claim_next(
    session: Session,
    *,
    now: datetime,
    lease_until: datetime,
    max_attempts: int,
    worker: str,
) -> tuple[str, int] | None:
    """Claim, for process ``worker``, the mission :func:`next_mission` picks: (its id, the new
    attempt number), or None when no mission is queued. Picking again after a lost
    compare-and-set ends: each loss is another claimer's win, and the queue is finite."""
    while True:
        mission_id = next_mission(session, max_attempts=max_attempts)
        if mission_id is None:
            return None
        attempt = repo.claim_mission(
            session, mission_id, now=now, lease_until=lease_until, max_attempts=max_attempts, worker=worker
        )
        if attempt is not None:
            return mission_id, attempt
