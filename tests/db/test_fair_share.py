"""The fair share of the planners (app/db/fair_share.py) on PostgreSQL and SQLite: which mission
a free planner claims, and that concurrent claimers never claim one mission twice.

Missions are inserted straight into the tables (the claim reads only their queue columns), with
explicit creation and claim times, so every answer here is known in advance."""

from __future__ import annotations

import threading
import uuid
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta

import pytest
import sqlalchemy as sa
from sqlalchemy.engine import Engine

from app.db import fair_share
from app.db import repository as repo
from app.db.engine import make_engine, session_scope
from app.db.migrate import upgrade
from app.db.models import Mission, MissionStatus, utcnow
from tests.conftest import PG_URL, drop_database, recreate_database

T0 = datetime(2026, 12, 22, 9, 0, tzinfo=UTC)
MAX_ATTEMPTS = 3


@pytest.fixture(params=["postgresql", "sqlite"])
def engine(request: pytest.FixtureRequest) -> Iterator[Engine]:
    if request.param == "postgresql":
        # A database of its own: the run's database is watched by the run's Celery worker, whose
        # deliveries (doorbells) would claim these missions too, the fair share picking them.
        url = sa.engine.make_url(PG_URL)
        url = url.set(database=f"{url.database}_fair_share")
        own_url = recreate_database(url.render_as_string(hide_password=False))
        upgrade(own_url)
        pg = make_engine(own_url)
        yield pg
        pg.dispose()
        drop_database(own_url)
        return
    sqlite = make_engine(request.getfixturevalue("sqlite_url"))
    yield sqlite
    sqlite.dispose()


def _queue(engine: Engine, tenant: str, count: int, *, start_s: float) -> list[str]:
    """``count`` queued missions of ``tenant``, created one second apart from T0 + start_s."""
    ids = []
    with session_scope(engine) as session:
        repo.ensure_tenant(session, tenant, now=T0)
        for index in range(count):
            mission_id = f"{tenant}-{index + 1}-{uuid.uuid4().hex[:6]}"
            repo.add_mission(
                session,
                Mission(
                    id=mission_id,
                    tenant=tenant,
                    name=f"{tenant} {index + 1}",
                    status=MissionStatus.queued.value,
                    scenario={},
                    request_hash="0" * 64,
                    profile={},
                    created_at=T0 + timedelta(seconds=start_s + index),
                    enqueued_at=utcnow(),  # sent, as POST does: no reconciler of the run sends it
                ),
            )
            ids.append(mission_id)
    return ids


def _claim(engine: Engine, at_s: float, worker: str = "planner@host:1") -> str | None:
    """A claim at T0 + 1 h + ``at_s``; its lease lasts an hour from the real clock, so that no
    reconciler of the run (the session's Celery worker) takes the mission back meanwhile."""
    now = T0 + timedelta(hours=1, seconds=at_s)
    with session_scope(engine) as session:
        claimed = fair_share.claim_next(
            session,
            now=now,
            lease_until=utcnow() + timedelta(hours=1),
            max_attempts=MAX_ATTEMPTS,
            worker=worker,
        )
    return claimed[0] if claimed is not None else None


def _finish(engine: Engine, mission_id: str) -> None:
    with session_scope(engine) as session:
        mission = repo.get_mission(session, mission_id)
        assert mission is not None
        assert repo.finish_unsuccessful(
            session,
            mission_id,
            mission.attempt,
            status=MissionStatus.canceled,
            trials=[],
            error=None,
            now=T0 + timedelta(hours=2),
        )


def test_one_planner_goes_round_the_tenants_first_in_first_out_within_each(engine: Engine) -> None:
    """alpha queues 4 missions, then bravo 1, then charlie 2; one planner runs them one at a time.
    First in, first out would run alpha's four first."""
    alpha = _queue(engine, "alpha", 4, start_s=0)
    bravo = _queue(engine, "bravo", 1, start_s=10)
    charlie = _queue(engine, "charlie", 2, start_s=20)
    order = []
    for step in range(7):
        mission_id = _claim(engine, at_s=step)
        assert mission_id is not None
        order.append(mission_id)
        _finish(engine, mission_id)
    assert _claim(engine, at_s=99) is None
    assert order == [alpha[0], bravo[0], charlie[0], alpha[1], charlie[1], alpha[2], alpha[3]]


def test_a_tenant_with_missions_running_gives_way_to_one_without(engine: Engine) -> None:
    """Two planners: alpha's first mission runs; bravo was served more recently than alpha, yet
    the second planner takes bravo's mission because alpha already has one running."""
    alpha = _queue(engine, "alpha", 3, start_s=0)
    bravo = _queue(engine, "bravo", 2, start_s=10)
    assert _claim(engine, at_s=0) == alpha[0]
    assert _claim(engine, at_s=1) == bravo[0]
    _finish(engine, bravo[0])  # bravo: served at +1 s, nothing running; alpha: served at 0, one running
    assert _claim(engine, at_s=2) == bravo[1]
    _finish(engine, alpha[0])
    _finish(engine, bravo[1])
    assert _claim(engine, at_s=3) == alpha[1]


def test_canceled_and_running_missions_are_never_picked(engine: Engine) -> None:
    """A tenant whose only queued mission was canceled is not waited for; a running mission is
    not claimed again."""
    alpha = _queue(engine, "alpha", 2, start_s=0)
    bravo = _queue(engine, "bravo", 1, start_s=10)
    with session_scope(engine) as session:
        assert repo.request_cancel(session, bravo[0], now=T0)
    assert _claim(engine, at_s=0) == alpha[0]
    assert _claim(engine, at_s=1) == alpha[1]
    assert _claim(engine, at_s=2) is None


def test_concurrent_claimers_claim_each_mission_exactly_once(engine: Engine) -> None:
    """``claimers`` threads, each with its own connection, claim until nothing is queued; every
    mission is claimed by exactly one of them, and has exactly one attempt."""
    ids = [
        *_queue(engine, "alpha", 30, start_s=0),
        *_queue(engine, "bravo", 10, start_s=100),
        *_queue(engine, "charlie", 20, start_s=200),
    ]
    claimers = 8
    url = engine.url.render_as_string(hide_password=False)
    claimed: dict[int, list[str]] = {index: [] for index in range(claimers)}
    errors: list[BaseException] = []
    start = threading.Barrier(claimers)

    def claim_all(index: int) -> None:
        own = make_engine(url)
        try:
            start.wait()
            while True:
                mission_id = _claim(own, at_s=index, worker=f"planner@host:{index}")
                if mission_id is None:
                    return
                claimed[index].append(mission_id)
        except BaseException as exc:
            errors.append(exc)
        finally:
            own.dispose()

    threads = [threading.Thread(target=claim_all, args=(index,)) for index in range(claimers)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=300)
    assert not errors, errors
    every = [mission_id for missions in claimed.values() for mission_id in missions]
    assert sorted(every) == sorted(ids), "a mission was claimed twice or never"
    with engine.connect() as conn:
        attempts = dict(
            conn.execute(
                sa.text("SELECT mission_id, count(*) FROM mission_attempts GROUP BY mission_id")
            ).all()
        )
        statuses = {row[0] for row in conn.execute(sa.text("SELECT DISTINCT status FROM missions")).all()}
    assert attempts == dict.fromkeys(ids, 1)
    assert statuses == {"running"}


def test_the_pick_probes_indexes_per_tenant_and_scans_no_missions(sqlite_url: str) -> None:
    """SQLite's plan of the pick (its EXPLAIN QUERY PLAN does not depend on the data): the
    tenants are scanned, and per tenant its oldest queued mission is found in the partial index
    of queued missions and its running missions in the index on tenant and status; the missions
    table itself is never scanned, so the pick costs the same with 10 or 10,000 queued missions."""
    engine = make_engine(sqlite_url)
    try:
        query = fair_share.pick_query(max_attempts=MAX_ATTEMPTS)
        sql = str(query.compile(dialect=engine.dialect, compile_kwargs={"literal_binds": True}))
        with engine.connect() as conn:
            details = [str(row[3]) for row in conn.exec_driver_sql("EXPLAIN QUERY PLAN " + sql)]
    finally:
        engine.dispose()
    assert not [d for d in details if d.startswith("SCAN missions")], details
    assert "SEARCH missions USING INDEX ix_missions_queued_tenant_created_at_id (tenant=?)" in details
    assert any(
        d.startswith("SEARCH missions USING COVERING INDEX ix_missions_tenant_status_created_at")
        for d in details
    ), details
