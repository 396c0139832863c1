"""The Celery task body on the real PostgreSQL: claim by compare-and-set, so a redelivered
message does nothing; every run is logged; the Celery configuration is safe. The reconciler has
its own tests (tests/services/test_liveness.py)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from datetime import timedelta

import pytest
import sqlalchemy as sa
from sqlalchemy.engine import Engine

import workers.celery_app as celery_module
from app.config import Settings, get_settings
from app.db import repository as repo
from app.db.engine import session_scope
from app.db.models import DEFAULT_TENANT, utcnow
from app.services.missions import accept_mission
from app.services.queue import PLAN_MISSION_TASK
from tests.conftest import mission_row, small_scenario
from tests.fakes import Recorder
from workers.tasks import plan_mission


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
    accepted = accept_mission(
        engine, recorder, settings, DEFAULT_TENANT, small_scenario(), idempotency_key=None
    )
    assert recorder.sent == [accepted.record.mission.id]
    return accepted.record.mission.id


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
    before = mission_row(clean_pg, mission_id)
    trials = _trial_ids(clean_pg, mission_id)
    assert before.status == "succeeded" and before.attempt == 1

    assert plan_mission.run(mission_id) == "skipped"
    after = mission_row(clean_pg, mission_id)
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
            session,
            mission_id,
            now=now,
            lease_until=now + timedelta(hours=1),
            max_attempts=3,
            worker="other@host:1",
        )
    assert attempt == 1
    assert plan_mission.run(mission_id) == "skipped"
    row = mission_row(clean_pg, mission_id)
    assert (row.status, row.attempt, row.started_at, row.worker) == ("running", 1, now, "other@host:1")
    assert _trial_ids(clean_pg, mission_id) == []


def test_a_redelivery_never_takes_over_a_mission_whose_lease_expired(
    clean_pg: Engine, task_settings: Settings
) -> None:
    """Only a reconciler decides that an owner is dead (after its own grace period)."""
    mission_id = _accept(clean_pg, task_settings)
    expired = utcnow() - timedelta(seconds=1)
    with session_scope(clean_pg) as session:
        repo.claim_mission(
            session, mission_id, now=expired, lease_until=expired, max_attempts=3, worker="gone@host:1"
        )
    assert plan_mission.run(mission_id) == "skipped"
    assert mission_row(clean_pg, mission_id).attempt == 1


def test_unknown_or_canceled_missions_are_skipped(clean_pg: Engine, task_settings: Settings) -> None:
    assert plan_mission.run("no-such-mission") == "skipped"
    mission_id = _accept(clean_pg, task_settings)
    with session_scope(clean_pg) as session:
        assert repo.request_cancel(session, mission_id, now=utcnow())
    assert plan_mission.run(mission_id) == "skipped"
    assert mission_row(clean_pg, mission_id).status == "canceled"


def test_every_run_is_logged_with_its_process_and_outcome(clean_pg: Engine, task_settings: Settings) -> None:
    mission_id = _accept(clean_pg, task_settings)
    assert plan_mission.run(mission_id) == "succeeded"
    with session_scope(clean_pg) as session:
        (run,) = repo.list_attempts(session, mission_id)
    assert (run.attempt, run.outcome) == (1, "succeeded")
    assert run.worker.endswith(f":{os.getpid()}")
    assert run.claimed_at <= run.heartbeat_at == run.finished_at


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


def test_celery_recycles_children_and_fails_sends_fast() -> None:
    conf = celery_module.celery_app.conf
    settings = get_settings()
    assert conf.worker_max_tasks_per_child == settings.worker_max_tasks_per_child
    assert conf.worker_max_memory_per_child == settings.worker_max_memory_mb * 1024
    assert conf.worker_concurrency == settings.worker_concurrency
    assert conf.broker_connection_max_retries is None
    assert conf.task_publish_retry_policy["max_retries"] == 1


def test_settings_refuse_time_limits_out_of_order() -> None:
    with pytest.raises(ValueError) as error:
        Settings(task_soft_time_limit_s=100, task_time_limit_s=90, broker_visibility_timeout_s=80)
    message = str(error.value)
    assert "task_soft_time_limit_s must exceed mission_time_limit_s" in message
    assert "task_time_limit_s must exceed task_soft_time_limit_s" in message
    assert "broker_visibility_timeout_s must exceed task_time_limit_s" in message


def test_settings_refuse_a_lease_shorter_than_two_heartbeats() -> None:
    with pytest.raises(ValueError, match="lease_s must be at least twice heartbeat_interval_s"):
        Settings(lease_s=10, heartbeat_interval_s=6)
