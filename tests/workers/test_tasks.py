"""The Celery task body on the real PostgreSQL: claim by compare-and-set, so a redelivered
message does nothing; orphans are taken over or failed; the Celery configuration is safe."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import timedelta

import pytest
import sqlalchemy as sa
from sqlalchemy.engine import Engine

import workers.celery_app as celery_module
from app.config import Settings, get_settings
from app.db import repository as repo
from app.db.engine import session_scope
from app.db.models import Mission, utcnow
from app.services.missions import accept_mission
from app.services.queue import PLAN_MISSION_TASK
from app.services.recovery import resend_orphans
from tests.conftest import small_scenario
from workers.tasks import plan_mission


class Recorder:
    """A dispatcher that only remembers what it was asked to send."""

    def __init__(self) -> None:
        self.sent: list[str] = []

    def send(self, mission_id: str) -> None:
        self.sent.append(mission_id)

    def ping(self) -> None:
        pass


@pytest.fixture
def task_settings(clean_pg: Engine, pg_url: str, monkeypatch: pytest.MonkeyPatch) -> Iterator[Settings]:
    """Point the worker module (its settings and engine) at the test database."""
    monkeypatch.setenv("SARPLAN_DATABASE_URL", pg_url)
    monkeypatch.delenv("SARPLAN_BROKER_URL", raising=False)
    get_settings.cache_clear()
    monkeypatch.setattr(celery_module, "_engine", None)
    yield get_settings()
    if celery_module._engine is not None:
        celery_module._engine.dispose()
    get_settings.cache_clear()


def _accept(engine: Engine, settings: Settings) -> str:
    recorder = Recorder()
    accepted = accept_mission(engine, recorder, settings, small_scenario(), idempotency_key=None)
    assert recorder.sent == [accepted.record.mission.id]
    return accepted.record.mission.id


def _row(engine: Engine, mission_id: str) -> Mission:
    with session_scope(engine) as session:
        mission = repo.get_mission(session, mission_id)
        assert mission is not None
        return mission


def _trial_ids(engine: Engine, mission_id: str) -> list[int]:
    with engine.connect() as conn:
        rows = conn.execute(
            sa.text("SELECT id FROM trials WHERE mission_id = :m ORDER BY id"), {"m": mission_id}
        )
        return [r[0] for r in rows]


def test_a_redelivered_message_for_a_finished_mission_does_nothing(
    clean_pg: Engine, task_settings: Settings
) -> None:
    mission_id = _accept(clean_pg, task_settings)
    assert plan_mission.run(mission_id) == "succeeded"
    before = _row(clean_pg, mission_id)
    trials = _trial_ids(clean_pg, mission_id)
    assert before.status == "succeeded" and before.attempt == 1

    assert plan_mission.run(mission_id) == "skipped"
    after = _row(clean_pg, mission_id)
    assert (after.status, after.attempt, after.finished_at) == (
        "succeeded",
        1,
        before.finished_at,
    )
    assert _trial_ids(clean_pg, mission_id) == trials


def test_a_redelivered_message_for_a_running_mission_does_nothing(
    clean_pg: Engine, task_settings: Settings
) -> None:
    mission_id = _accept(clean_pg, task_settings)
    now = utcnow()
    with session_scope(clean_pg) as session:
        # Another worker holds the mission.
        attempt = repo.claim_mission(
            session, mission_id, now=now, lease_until=now + timedelta(hours=1), max_attempts=3
        )
    assert attempt == 1
    assert plan_mission.run(mission_id) == "skipped"
    row = _row(clean_pg, mission_id)
    assert (row.status, row.attempt, row.started_at) == ("running", 1, now)
    assert _trial_ids(clean_pg, mission_id) == []


def test_unknown_or_canceled_missions_are_skipped(clean_pg: Engine, task_settings: Settings) -> None:
    assert plan_mission.run("no-such-mission") == "skipped"
    mission_id = _accept(clean_pg, task_settings)
    with session_scope(clean_pg) as session:
        assert repo.request_cancel(session, mission_id, now=utcnow())
    assert plan_mission.run(mission_id) == "skipped"
    assert _row(clean_pg, mission_id).status == "canceled"


def test_a_mission_whose_worker_died_is_taken_over_then_given_up(
    clean_pg: Engine, task_settings: Settings
) -> None:
    mission_id = _accept(clean_pg, task_settings)
    expired = utcnow() - timedelta(seconds=1)
    with session_scope(clean_pg) as session:
        repo.claim_mission(session, mission_id, now=expired, lease_until=expired, max_attempts=3)
    recorder = Recorder()
    assert resend_orphans(clean_pg, recorder, task_settings) == [mission_id]
    assert plan_mission.run(mission_id) == "succeeded"
    assert _row(clean_pg, mission_id).attempt == 2

    lost = _accept(clean_pg, task_settings)
    with session_scope(clean_pg) as session:
        for _ in range(task_settings.max_attempts):
            repo.claim_mission(session, lost, now=utcnow(), lease_until=expired, max_attempts=3)
    assert _row(clean_pg, lost).attempt == 3
    assert resend_orphans(clean_pg, recorder, task_settings) == []
    row = _row(clean_pg, lost)
    assert row.status == "failed"
    assert row.error == {
        "type": "urn:sarplan:problem:worker-lost",
        "title": "Worker lost",
        "detail": "the mission's worker was lost on each of its 3 attempts",
    }


def test_queued_missions_are_resent_only_once_their_message_is_stale(
    clean_pg: Engine, task_settings: Settings
) -> None:
    mission_id = _accept(clean_pg, task_settings)
    recorder = Recorder()
    assert resend_orphans(clean_pg, recorder, task_settings) == []
    stale = utcnow() - timedelta(seconds=task_settings.broker_visibility_timeout_s + 1)
    with clean_pg.begin() as conn:
        conn.execute(sa.text("UPDATE missions SET enqueued_at = :t"), {"t": stale})
    assert resend_orphans(clean_pg, recorder, task_settings) == [mission_id]
    assert recorder.sent == [mission_id]


def test_the_worker_engine_is_created_after_fork(task_settings: Settings) -> None:
    inherited = celery_module.get_engine()
    celery_module._create_engine_after_fork()
    assert celery_module.get_engine() is not inherited
    assert str(celery_module.get_engine().url) == task_settings.database_url


def test_celery_configuration_is_json_only_acks_late_and_ordered() -> None:
    conf = celery_module.celery_app.conf
    assert conf.task_serializer == "json"
    assert conf.result_serializer == "json"
    assert conf.accept_content == ["json"]
    assert conf.task_acks_late is True
    assert conf.task_reject_on_worker_lost is True
    assert conf.worker_prefetch_multiplier == 1
    assert conf.task_ignore_result is True
    settings = get_settings()
    visibility = conf.broker_transport_options["visibility_timeout"]
    assert conf.result_backend_transport_options["visibility_timeout"] == visibility
    assert settings.solver_time_limit_s < conf.task_soft_time_limit < conf.task_time_limit < visibility
    assert PLAN_MISSION_TASK in celery_module.celery_app.tasks


def test_settings_refuse_time_limits_out_of_order() -> None:
    with pytest.raises(ValueError) as error:
        Settings(task_soft_time_limit_s=100, task_time_limit_s=90, broker_visibility_timeout_s=80)
    message = str(error.value)
    assert "task_soft_time_limit_s must exceed mission_time_limit_s + solver_time_limit_s (1920 s)" in message
    assert "task_time_limit_s must exceed task_soft_time_limit_s" in message
    assert "broker_visibility_timeout_s must exceed task_time_limit_s" in message


class Unreachable:
    """A broker that is down."""

    def send(self, mission_id: str) -> None:
        raise ConnectionError("broker down")

    def ping(self) -> None:
        raise ConnectionError("broker down")


def test_a_mission_whose_send_failed_is_sent_at_the_next_recovery_round(
    clean_pg: Engine, task_settings: Settings
) -> None:
    accepted = accept_mission(clean_pg, Unreachable(), task_settings, small_scenario(), idempotency_key=None)
    mission_id = accepted.record.mission.id
    row = _row(clean_pg, mission_id)
    assert (row.status, row.enqueued_at) == ("queued", None)
    recorder = Recorder()
    assert resend_orphans(clean_pg, recorder, task_settings) == [mission_id]
    assert recorder.sent == [mission_id]
    assert _row(clean_pg, mission_id).enqueued_at is not None
    assert resend_orphans(clean_pg, recorder, task_settings) == []
