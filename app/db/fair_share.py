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
the number of tenants, not of queued missions: per tenant one probe of
``ix_missions_tenant_status_created_at``, and the running missions counted through
``ix_missions_status_created_at``.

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
    """The policy as one SELECT: the picked mission's id (no row when nothing is queued)."""

    def queued_of_tenant() -> SelectOfScalar[str]:
        return select(Mission.id).where(
            col(Mission.tenant) == col(Tenant.name),
            col(Mission.status) == MissionStatus.queued.value,
            col(Mission.attempt) < max_attempts,
        )

    running = (
        select(col(Mission.tenant).label("tenant"), sa.func.count().label("missions"))
        .where(col(Mission.status).in_(_HOLDING_A_PLANNER))
        .group_by(col(Mission.tenant))
        .subquery("running")
    )
    oldest = (
        queued_of_tenant()
        .order_by(col(Mission.created_at), col(Mission.id))
        .limit(1)
        .correlate(Tenant)
        .scalar_subquery()
    )
    query = (
        select(oldest)
        .select_from(Tenant)
        .outerjoin(running, running.c.tenant == col(Tenant.name))
        .where(queued_of_tenant().correlate(Tenant).exists())
        .order_by(
            sa.func.coalesce(running.c.missions, 0),
            col(Tenant.served_at).asc().nulls_first(),
            col(Tenant.name),
        )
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
