"""The API while a dependency is down: 503 problem+json with Retry-After, nothing half-stored,
and reads that need only the database keep working while the broker is down. (Outages of
running servers, with missions in flight, are in tests/faults.)"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import timedelta

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.api.main import create_app
from app.config import Settings
from app.db import repository as repo
from app.db.engine import session_scope
from app.db.models import DEFAULT_TENANT, utcnow
from app.services.missions import accept_mission
from tests.conftest import TEST_HOSTS, TEST_QUEUE, small_scenario
from tests.fakes import Recorder

# Nothing listens on port 1: connections are refused at once, as with a server that is down.
DOWN_DB = "postgresql+psycopg://postgres@127.0.0.1:1/sarplan"
DOWN_BROKER = "redis://127.0.0.1:1/0"


@pytest.fixture
def no_database(redis_url: str) -> Iterator[TestClient]:
    settings = Settings(
        database_url=DOWN_DB, broker_url=redis_url, task_queue=TEST_QUEUE, allowed_hosts=TEST_HOSTS
    )
    with TestClient(create_app(settings)) as client:
        yield client


@pytest.fixture
def no_broker(clean_pg: Engine, pg_url: str) -> Iterator[TestClient]:
    settings = Settings(
        database_url=pg_url, broker_url=DOWN_BROKER, task_queue=TEST_QUEUE, allowed_hosts=TEST_HOSTS
    )
    with TestClient(create_app(settings)) as client:
        yield client


def _assert_unavailable(response: object, problem: str) -> None:
    assert getattr(response, "status_code", None) == 503
    headers = response.headers  # type: ignore[attr-defined]
    body = response.json()  # type: ignore[attr-defined]
    assert headers["content-type"] == "application/problem+json"
    assert int(headers["Retry-After"]) >= 1
    assert body["type"] == f"urn:sarplan:problem:{problem}"
    assert body["status"] == 503


def test_every_route_answers_503_while_the_database_is_down(no_database: TestClient) -> None:
    for response in (
        no_database.post("/missions", json=small_scenario()),
        no_database.get("/missions"),
        no_database.get("/missions/00000000-0000-4000-8000-000000000000"),
        no_database.post("/missions/00000000-0000-4000-8000-000000000000/cancel"),
        no_database.get("/profiles"),
    ):
        _assert_unavailable(response, "database-unavailable")
    assert no_database.get("/readyz").status_code == 503
    assert no_database.get("/healthz").status_code == 200


def test_a_mission_is_refused_and_not_stored_while_the_broker_is_down(
    no_broker: TestClient, clean_pg: Engine
) -> None:
    response = no_broker.post("/missions", json=small_scenario())
    _assert_unavailable(response, "broker-unavailable")
    assert "nothing was stored" in response.json()["detail"]
    with clean_pg.connect() as conn:
        assert conn.execute(sa.text("SELECT count(*) FROM missions")).scalar_one() == 0
    # An invalid request is still told what is wrong with it.
    assert no_broker.post("/missions", json=small_scenario(cell_size_m=-1)).status_code == 422


def test_reads_and_cancels_work_while_the_broker_is_down(
    no_broker: TestClient, clean_pg: Engine, broker_settings: Settings
) -> None:
    accepted = accept_mission(
        clean_pg, Recorder(), broker_settings, DEFAULT_TENANT, small_scenario(), idempotency_key=None
    )
    mission_id = accepted.record.mission.id
    assert no_broker.get("/missions").status_code == 200
    assert no_broker.get(f"/missions/{mission_id}").json()["status"] == "queued"
    assert no_broker.get("/profiles").status_code == 200
    assert no_broker.post(f"/missions/{mission_id}/cancel").json()["status"] == "canceled"
    ready = no_broker.get("/readyz")
    assert ready.status_code == 503
    assert "broker" in ready.json()["detail"]


def test_a_scenario_asking_for_other_solver_threads_is_refused_at_submission(
    no_broker: TestClient,
) -> None:
    response = no_broker.post("/missions", json=small_scenario(solver={"threads": 2}))
    assert response.status_code == 422
    (error,) = response.json()["errors"]
    assert error["pointer"] == "/solver/threads"
    assert "1 thread(s) per solve" in error["detail"]


def test_every_come_back_later_answer_sends_the_one_retry_after(
    redis_url: str, clean_pg: Engine, pg_url: str
) -> None:
    """README "Retry-After": whichever dependency is down, and while a mission is unfinished, the
    answer sends SARPLAN_RETRY_AFTER_S (here 7, not the default); a 429 sends its own wait."""
    waits: dict[str, str | None] = {}
    down_db = Settings(
        database_url=DOWN_DB,
        broker_url=redis_url,
        task_queue=TEST_QUEUE,
        retry_after_s=7,
        allowed_hosts=TEST_HOSTS,
    )
    with TestClient(create_app(down_db)) as client:
        for name, response in (
            ("database: GET /missions", client.get("/missions")),
            ("database: cancel", client.post("/missions/00000000-0000-4000-8000-000000000000/cancel")),
            ("database: /readyz", client.get("/readyz")),
        ):
            assert response.status_code == 503, (name, response.text)
            waits[name] = response.headers.get("Retry-After")
    down_broker = Settings(
        database_url=pg_url,
        broker_url=DOWN_BROKER,
        task_queue=TEST_QUEUE,
        retry_after_s=7,
        allowed_hosts=TEST_HOSTS,
    )
    accepted = accept_mission(
        clean_pg, Recorder(), down_broker, DEFAULT_TENANT, small_scenario(), idempotency_key=None
    )
    mission_id = accepted.record.mission.id
    # Claimed by a process of this test with a long lease: no worker of the test run plans it.
    with session_scope(clean_pg) as session:
        now = utcnow()
        assert repo.claim_mission(
            session, mission_id, now=now, lease_until=now + timedelta(hours=1), max_attempts=3, worker="t@h:1"
        )
    with TestClient(create_app(down_broker)) as client:
        for name, response in (
            ("broker: POST /missions", client.post("/missions", json=small_scenario())),
            ("broker: /readyz", client.get("/readyz")),
        ):
            assert response.status_code == 503, (name, response.text)
            waits[name] = response.headers.get("Retry-After")
        unfinished = client.get(f"/missions/{mission_id}")
        assert unfinished.status_code == 200 and unfinished.json()["status"] == "running"
        waits["running mission: GET"] = unfinished.headers.get("Retry-After")
        not_ready = client.get(f"/missions/{mission_id}/plan")
        assert not_ready.status_code == 409
        waits["running mission: GET /plan"] = not_ready.headers.get("Retry-After")
    assert waits == dict.fromkeys(waits, "7"), waits
