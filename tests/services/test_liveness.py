"""Liveness on the real PostgreSQL, one round at a time: the reconciler (expired leases, stale
sends, its grace after an outage), the heartbeat (lease, cancel, release, takeover, progress kept
through an outage) and waiting out a database outage. Clocks are injected: no test here waits
for a timer. The same machinery against killed processes is in tests/faults."""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime, timedelta

import pytest
import sqlalchemy as sa
from sqlalchemy.engine import Engine

from app.config import Settings
from app.db import repository as repo
from app.db.engine import make_engine, session_scope
from app.db.models import DEFAULT_TENANT, utcnow
from app.planner import SearchProgress, Trial
from app.services.db_retry import with_db_retry
from app.services.errors import DatabaseUnavailableError
from app.services.heartbeat import Heartbeat
from app.services.missions import accept_mission
from app.services.reconciler import Reconciler
from tests.conftest import mission_row, small_scenario
from tests.fakes import Recorder, Unreachable

# Nothing listens on port 1: connecting fails at once, as with a database that is down.
DOWN_URL = "postgresql+psycopg://postgres@127.0.0.1:1/sarplan"


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def settings(pg_url: str) -> Settings:
    return Settings(database_url=pg_url, broker_url="redis://127.0.0.1:6379/15")


def _accept(engine: Engine, settings: Settings) -> str:
    accepted = accept_mission(
        engine, Recorder(), settings, DEFAULT_TENANT, small_scenario(), idempotency_key=None
    )
    return accepted.record.mission.id


def _claim(engine: Engine, mission_id: str, *, lease_until: datetime, worker: str = "w@host:1") -> int:
    with session_scope(engine) as session:
        attempt = repo.claim_mission(
            session, mission_id, now=utcnow(), lease_until=lease_until, max_attempts=3, worker=worker
        )
    assert attempt is not None
    return attempt


def _sent_at(engine: Engine, mission_id: str, when: datetime | None) -> None:
    with engine.begin() as conn:
        conn.execute(
            sa.text("UPDATE missions SET enqueued_at = :t WHERE id = :m"), {"t": when, "m": mission_id}
        )


def _ready(reconciler: Reconciler, clock: Clock, settings: Settings) -> None:
    """A first round (it reaches the database), then past the grace period."""
    reconciler.run_once()
    clock.now += settings.lease_grace_s


# --- the reconciler -------------------------------------------------------------------------------


def test_an_expired_lease_goes_back_to_the_queue_and_is_sent(clean_pg: Engine, settings: Settings) -> None:
    mission_id = _accept(clean_pg, settings)
    _claim(clean_pg, mission_id, lease_until=utcnow() - timedelta(seconds=1))
    recorder, clock = Recorder(), Clock()
    reconciler = Reconciler(clean_pg, recorder, settings, clock=clock)
    _ready(reconciler, clock, settings)
    report = reconciler.run_once()
    assert (report.requeued, report.sent) == ([mission_id], [mission_id])
    row = mission_row(clean_pg, mission_id)
    assert (row.status, row.attempt, row.worker, row.lease_expires_at) == ("queued", 1, None, None)
    with session_scope(clean_pg) as session:
        assert [(a.attempt, a.outcome) for a in repo.list_attempts(session, mission_id)] == [(1, "lost")]
    # The next claim is attempt 2.
    assert _claim(clean_pg, mission_id, lease_until=utcnow() + timedelta(seconds=30)) == 2


def test_a_live_lease_is_left_alone(clean_pg: Engine, settings: Settings) -> None:
    mission_id = _accept(clean_pg, settings)
    _claim(clean_pg, mission_id, lease_until=utcnow() + timedelta(seconds=30))
    recorder, clock = Recorder(), Clock()
    reconciler = Reconciler(clean_pg, recorder, settings, clock=clock)
    _ready(reconciler, clock, settings)
    assert reconciler.run_once().requeued == []
    assert mission_row(clean_pg, mission_id).status == "running"


def test_leases_are_not_expired_until_the_reconciler_has_seen_the_database_for_its_grace(
    clean_pg: Engine, settings: Settings
) -> None:
    """After an outage every live owner gets two heartbeat intervals to renew first."""
    mission_id = _accept(clean_pg, settings)
    _claim(clean_pg, mission_id, lease_until=utcnow() - timedelta(seconds=1))
    clock = Clock()
    reconciler = Reconciler(clean_pg, Recorder(), settings, clock=clock)
    assert reconciler.run_once().leases_checked is False
    clock.now += settings.lease_grace_s - 0.5
    assert reconciler.run_once().leases_checked is False
    assert mission_row(clean_pg, mission_id).status == "running"

    # The database goes away and comes back: the grace starts again.
    reconciler._engine = make_engine(DOWN_URL)
    with pytest.raises(sa.exc.OperationalError):
        reconciler.run_once()
    reconciler._engine = clean_pg
    clock.now += 1
    assert reconciler.run_once().leases_checked is False
    clock.now += settings.lease_grace_s
    report = reconciler.run_once()
    assert report.leases_checked and report.requeued == [mission_id]


def test_a_mission_out_of_attempts_fails_and_an_orphaned_cancel_ends(
    clean_pg: Engine, settings: Settings
) -> None:
    lost = _accept(clean_pg, settings)
    canceling = _accept(clean_pg, settings)
    expired = utcnow() - timedelta(seconds=1)
    with clean_pg.begin() as conn:
        conn.execute(sa.text("UPDATE missions SET attempt = 2 WHERE id = :m"), {"m": lost})
    _claim(clean_pg, lost, lease_until=expired)
    _claim(clean_pg, canceling, lease_until=expired)
    with session_scope(clean_pg) as session:
        assert repo.request_cancel(session, canceling, now=utcnow())
    clock = Clock()
    reconciler = Reconciler(clean_pg, Recorder(), settings, clock=clock)
    _ready(reconciler, clock, settings)
    assert reconciler.run_once().ended == 2
    failed = mission_row(clean_pg, lost)
    assert failed.status == "failed"
    assert failed.error is not None and failed.error["type"] == "urn:sarplan:problem:worker-lost"
    assert "on each of its 3 attempts" in failed.error["detail"]
    assert mission_row(clean_pg, canceling).status == "canceled"


def test_queued_missions_are_sent_again_only_once_their_send_is_stale(
    clean_pg: Engine, settings: Settings
) -> None:
    mission_id = _accept(clean_pg, settings)
    recorder = Recorder()
    reconciler = Reconciler(clean_pg, recorder, settings, clock=Clock())
    # A process's first round sends every queued mission the queue does not hold (it may have
    # been sent to a process that died): an embedded restart plans at once.
    assert reconciler.run_once().sent == [mission_id]
    assert reconciler.run_once().sent == []
    _sent_at(clean_pg, mission_id, utcnow() - timedelta(seconds=settings.requeue_after_s - 5))
    assert reconciler.run_once().sent == []
    _sent_at(clean_pg, mission_id, utcnow() - timedelta(seconds=settings.requeue_after_s + 1))
    assert reconciler.run_once().sent == [mission_id]
    assert reconciler.run_once().sent == []  # its send time was refreshed
    assert recorder.sent == [mission_id, mission_id]
    # A send still waiting in the queue reaches it: nothing is sent.
    held = Reconciler(clean_pg, Recorder(in_queue=1), settings, clock=Clock())
    assert held.run_once().sent == []


def test_of_two_reconcilers_one_sends_and_a_held_mission_is_not_sent(
    clean_pg: Engine, settings: Settings
) -> None:
    a, b = Recorder(), Recorder()
    ra = Reconciler(clean_pg, a, settings, clock=Clock())
    rb = Reconciler(clean_pg, b, settings, clock=Clock())
    ra.run_once()  # their first rounds, on an empty queue
    rb.run_once()
    first, second = _accept(clean_pg, settings), _accept(clean_pg, settings)
    a.in_queue = b.in_queue = 1  # one send waits: one of the two missions needs one
    stale = utcnow() - timedelta(seconds=settings.requeue_after_s + 1)
    _sent_at(clean_pg, first, stale)
    _sent_at(clean_pg, second, stale)
    # Both see the same stale sends; the compare-and-set on the send time picks one sender.
    with session_scope(clean_pg) as session:
        seen = dict(repo.queued_not_sent_since(session, sent_before=utcnow()))
    assert set(seen) == {first, second}
    ra.run_once()
    rb.run_once()
    assert sorted(a.sent + b.sent) == [first]
    assert (
        mission_row(clean_pg, second).enqueued_at is not None
        and mission_row(clean_pg, second).enqueued_at > stale
    )
    # Two reconcilers that read the same send time at once: only the first compare-and-set wins.
    third = _accept(clean_pg, settings)
    _sent_at(clean_pg, third, stale)
    now = utcnow()
    outcomes = []
    for _ in range(2):
        with session_scope(clean_pg) as session:
            outcomes.append(repo.take_for_send(session, third, seen=stale, now=now))
    assert outcomes == [True, False]


def test_only_the_missing_sends_are_made_oldest_first(clean_pg: Engine, settings: Settings) -> None:
    """Three queued missions, all sent long ago, one send still waiting in the queue (a send is
    a doorbell: whichever mission it names, it claims one): two sends are missing, and the two
    oldest missions are sent; the third's send time is refreshed. One running mission needs
    none, and neither does a queued mission out of attempts (no delivery may claim it)."""
    ids = [_accept(clean_pg, settings) for _ in range(4)]
    running = _accept(clean_pg, settings)
    _claim(clean_pg, running, lease_until=utcnow() + timedelta(hours=1))
    stale = utcnow() - timedelta(seconds=settings.requeue_after_s + 1)
    for mission_id in ids:
        _sent_at(clean_pg, mission_id, stale)
    with clean_pg.begin() as conn:
        conn.execute(sa.text("UPDATE missions SET attempt = :n WHERE id = :m"), {"n": 3, "m": ids[3]})
    recorder = Recorder(in_queue=1)
    reconciler = Reconciler(clean_pg, recorder, settings, clock=Clock())
    assert reconciler.run_once().sent == ids[:2]
    refreshed = mission_row(clean_pg, ids[2]).enqueued_at
    assert refreshed is not None and refreshed > stale
    assert reconciler.run_once().sent == []
    recorder.in_queue = 3  # as many as the claimable queued missions: nothing is missing
    for mission_id in ids:
        _sent_at(clean_pg, mission_id, stale)
    assert reconciler.run_once().sent == []


def test_a_send_that_fails_is_tried_at_the_next_round(clean_pg: Engine, settings: Settings) -> None:
    mission_id = _accept(clean_pg, settings)
    _sent_at(clean_pg, mission_id, None)
    assert Reconciler(clean_pg, Unreachable(), settings, clock=Clock()).run_once().sent == []
    assert mission_row(clean_pg, mission_id).enqueued_at is None
    assert Reconciler(clean_pg, Recorder(), settings, clock=Clock()).run_once().sent == [mission_id]


# --- the heartbeat --------------------------------------------------------------------------------


def _heartbeat(engine: Engine, settings: Settings, clock: Clock) -> tuple[str, Heartbeat]:
    mission_id = _accept(engine, settings)
    lease = utcnow() + timedelta(seconds=settings.lease_s)
    attempt = _claim(engine, mission_id, lease_until=lease)
    return mission_id, Heartbeat(engine, mission_id, attempt, settings, clock=clock)


def test_the_heartbeat_renews_the_lease_when_due(clean_pg: Engine, settings: Settings) -> None:
    clock = Clock()
    mission_id, heart = _heartbeat(clean_pg, settings, clock)
    before = mission_row(clean_pg, mission_id)
    heart.beat()
    assert mission_row(clean_pg, mission_id).lease_expires_at == before.lease_expires_at  # not due yet
    clock.now += settings.heartbeat_interval_s
    heart.beat()
    after = mission_row(clean_pg, mission_id)
    assert after.heartbeat_at is not None and before.heartbeat_at is not None
    assert after.heartbeat_at > before.heartbeat_at
    assert after.lease_expires_at == after.heartbeat_at + timedelta(seconds=settings.lease_s)
    with session_scope(clean_pg) as session:
        (run,) = repo.list_attempts(session, mission_id)
    assert run.heartbeat_at == after.heartbeat_at
    assert not heart.must_stop


def test_a_release_asks_only_the_named_processes(clean_pg: Engine, settings: Settings) -> None:
    """A shutting-down worker names its own processes exactly: a worker whose node or pid merely
    begins with the same characters keeps its mission."""
    lease = utcnow() + timedelta(seconds=settings.lease_s)
    owners = ["sarplan-1@h:5", "sarplan-1@h:50", "sarplan-12@h:5", "sarplan-1@h.example:5"]
    missions = {}
    for owner in owners:
        mission_id = _accept(clean_pg, settings)
        _claim(clean_pg, mission_id, lease_until=lease, worker=owner)
        missions[owner] = mission_id
    with session_scope(clean_pg) as session:
        assert repo.request_release(session, workers={"sarplan-1@h:5", "sarplan-1@h:7"}) == 1
        assert repo.request_release(session, workers=set()) == 0
    asked = {owner for owner, m in missions.items() if mission_row(clean_pg, m).release_requested}
    assert asked == {"sarplan-1@h:5"}


def test_the_heartbeat_sees_a_cancel_a_release_and_a_takeover(clean_pg: Engine, settings: Settings) -> None:
    clock = Clock()
    mission_id, heart = _heartbeat(clean_pg, settings, clock)
    with session_scope(clean_pg) as session:
        repo.request_cancel(session, mission_id, now=utcnow())
    heart.beat()
    assert heart.cancel_requested and heart.must_stop

    other_id, other = _heartbeat(clean_pg, settings, clock)
    with session_scope(clean_pg) as session:
        assert repo.request_release(session, workers={"w@host:1", "w@host:12"}) == 1
    other.beat()
    assert other.release_requested and not other.cancel_requested

    # A reconciler gave the mission to another process: this attempt must stop, and write nothing.
    with clean_pg.begin() as conn:
        conn.execute(sa.text("UPDATE missions SET attempt = attempt + 1 WHERE id = :m"), {"m": other_id})
    other.record_progress(SearchProgress(3, []))
    clock.now += settings.heartbeat_interval_s
    other.beat()
    assert other.lost
    assert mission_row(clean_pg, other_id).trying_fleet_size is None


def test_progress_waits_out_an_outage_and_is_written_after(clean_pg: Engine, settings: Settings) -> None:
    clock = Clock()
    mission_id, heart = _heartbeat(clean_pg, settings, clock)
    trial = Trial(fleet_size=1, outcome="infeasible_by_bound", reason="time bound")
    heart.record_progress(SearchProgress(2, [trial]))
    heart._engine = make_engine(DOWN_URL)
    heart.beat()  # the database is down: nothing raised, nothing lost
    assert not heart.must_stop
    heart._engine = clean_pg
    heart.beat()
    row = mission_row(clean_pg, mission_id)
    assert row.trying_fleet_size == 2
    with session_scope(clean_pg) as session:
        assert [t.fleet_size for t in repo.list_trials(session, mission_id)] == [1]


# --- waiting out an outage ------------------------------------------------------------------------


def _flaky(failures: int, error: Exception) -> Callable[[], str]:
    calls = {"n": 0}

    def step() -> str:
        calls["n"] += 1
        if calls["n"] <= failures:
            raise error
        return "done"

    return step


def _outage() -> Exception:
    return sa.exc.OperationalError("SELECT 1", {}, ConnectionRefusedError("connection refused"))


def test_a_step_is_retried_through_an_outage() -> None:
    clock, waits = Clock(), []

    def sleep(seconds: float) -> None:
        waits.append(seconds)
        clock.now += seconds

    result = with_db_retry(_flaky(4, _outage()), what="testing", patience_s=60, clock=clock, sleep=sleep)
    assert result == "done"
    assert waits == [0.5, 1.0, 2.0, 4.0]


def test_an_outage_longer_than_the_patience_is_an_error() -> None:
    clock = Clock()

    def sleep(seconds: float) -> None:
        clock.now += seconds

    with pytest.raises(DatabaseUnavailableError, match="unreachable for 5 s while testing"):
        with_db_retry(_flaky(100, _outage()), what="testing", patience_s=5, clock=clock, sleep=sleep)


def test_an_error_that_is_not_an_outage_is_raised_at_once() -> None:
    integrity = sa.exc.IntegrityError("INSERT", {}, ValueError("duplicate key"))
    with pytest.raises(sa.exc.IntegrityError):
        with_db_retry(_flaky(1, integrity), what="testing", patience_s=60, sleep=lambda _: None)
