"""Embedded mode's own lifecycle: the planning budget, a queued cancel, and a shutdown that hands
running missions back to the queue for the next start."""

from __future__ import annotations

import os
import signal

from fastapi.testclient import TestClient

from app.api.main import create_app
from app.config import Settings
from app.db import repository as repo
from app.db.engine import make_engine, session_scope
from tests.conftest import FINISHED, TEST_HOSTS, slow_scenario, small_scenario, wait_for_status


def test_a_search_over_its_budget_fails_and_keeps_its_trials(sqlite_url: str) -> None:
    settings = Settings(
        database_url=sqlite_url,
        solver_time_limit_s=2,
        mission_time_limit_s=3,
        task_soft_time_limit_s=10,
        task_time_limit_s=20,
        broker_visibility_timeout_s=30,
        allowed_hosts=TEST_HOSTS,
    )
    with TestClient(create_app(settings)) as client:
        mission_id = client.post("/missions", json=slow_scenario()).json()["id"]
        done = wait_for_status(client, mission_id, FINISHED, timeout_s=60)
    # No fleet size up to 16 has a plan within 3 s, so there is no best plan to return.
    assert done["status"] == "failed"
    assert done["error"]["type"] == "urn:sarplan:problem:planning-time-limit"
    assert done["error"]["title"] == "Planning time limit exceeded"
    trials = done["progress"]["trials"]
    assert 5 <= len(trials) < 16
    assert [t["outcome"] for t in trials[:4]] == ["infeasible_by_bound"] * 4


def test_a_queued_mission_is_canceled_at_once(embedded_client: TestClient) -> None:
    busy = embedded_client.post("/missions", json=slow_scenario()).json()["id"]
    wait_for_status(embedded_client, busy, {"running"}, timeout_s=30)
    # One planning process, and it is busy: this one waits in the queue.
    waiting = embedded_client.post("/missions", json=small_scenario()).json()["id"]
    assert embedded_client.get(f"/missions/{waiting}").json()["status"] == "queued"

    canceled = embedded_client.post(f"/missions/{waiting}/cancel")
    assert canceled.status_code == 202
    assert canceled.json()["status"] == "canceled"
    assert canceled.json()["finished_at"] is not None
    assert "Retry-After" not in canceled.headers
    embedded_client.post(f"/missions/{busy}/cancel")
    assert wait_for_status(embedded_client, busy, FINISHED, timeout_s=30)["status"] == "canceled"
    # The pool skips the canceled one when its turn comes.
    assert embedded_client.get(f"/missions/{waiting}").json()["attempt"] == 0


def test_shutdown_requeues_a_running_mission_for_the_next_start(
    embedded_settings: Settings,
) -> None:
    with TestClient(create_app(embedded_settings)) as client:
        mission_id = client.post("/missions", json=slow_scenario()).json()["id"]
        wait_for_status(
            client,
            mission_id,
            {"running"},
            timeout_s=30,
            until=lambda m: m["progress"]["trials_finished"] >= 5,
        )
    engine = make_engine(embedded_settings.database_url)
    with session_scope(engine) as session:
        mission = repo.get_mission(session, mission_id)
        assert mission is not None
        assert (mission.status, mission.attempt, mission.trying_fleet_size) == ("queued", 0, None)
    engine.dispose()

    with TestClient(create_app(embedded_settings)) as client:
        again = wait_for_status(client, mission_id, {"running"}, timeout_s=30)
        assert again["attempt"] == 1
        client.post(f"/missions/{mission_id}/cancel")
        assert wait_for_status(client, mission_id, FINISHED, timeout_s=30)["status"] == "canceled"


def test_a_killed_planning_process_takes_only_its_own_mission_with_it(sqlite_url: str) -> None:
    """Out-of-memory kill of the embedded child: the API keeps answering, a new child starts and
    the reconciler gives the mission back once its lease expires (short settings here)."""
    settings = Settings(
        database_url=sqlite_url,
        lease_s=4,
        heartbeat_interval_s=1,
        reconcile_interval_s=1,
        allowed_hosts=TEST_HOSTS,
    )
    with TestClient(create_app(settings)) as client:
        mission_id = client.post("/missions", json=slow_scenario()).json()["id"]
        first = wait_for_status(client, mission_id, {"running"}, timeout_s=60)
        assert first["heartbeat_age_s"] is not None and first["worker"].startswith("embedded@")
        dispatcher = client.app.state.dispatcher  # type: ignore[attr-defined]
        (pid,) = dispatcher.child_pids()
        assert first["worker"].endswith(f":{pid}")
        os.kill(pid, signal.SIGKILL)
        assert client.get("/healthz").status_code == 200
        again = wait_for_status(
            client, mission_id, {"running"}, timeout_s=90, until=lambda m: m["attempt"] == 2
        )
        assert not again["worker"].endswith(f":{pid}")
        client.post(f"/missions/{mission_id}/cancel")
        assert wait_for_status(client, mission_id, FINISHED, timeout_s=60)["status"] == "canceled"
    engine = make_engine(sqlite_url)
    with session_scope(engine) as session:
        runs = [(a.attempt, a.outcome) for a in repo.list_attempts(session, mission_id)]
    engine.dispose()
    assert runs == [(1, "lost"), (2, "canceled")]
