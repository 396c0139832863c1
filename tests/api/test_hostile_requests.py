"""Requests that used to hold the SQLite write lock or the CPU: they must neither block other
clients nor fail a mission that is planning (embedded mode, SQLite, real planning children)."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.config import Settings
from app.services import missions as mission_service
from tests.conftest import slow_scenario, small_scenario, wait_for_status


@pytest.fixture
def embedded_client(embedded_settings: Settings) -> Iterator[TestClient]:
    """The embedded app with two validation slots: these tests are about locks, so a held
    validation leaves a slot to another POST (with one, it would wait for the slot:
    tests/api/test_validation_work.py)."""
    settings = embedded_settings.model_copy(update={"validation_concurrency": 2})
    with TestClient(create_app(settings)) as client:
        yield client


def test_a_slow_validation_blocks_no_one_and_fails_no_mission(
    embedded_client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Validation that takes as long as it likes (here: until the test lets it go) holds no lock:
    reads, another POST and the planning mission's own writes all go on meanwhile."""
    planning = embedded_client.post("/missions", json=slow_scenario()).json()["id"]
    wait_for_status(
        embedded_client, planning, {"running"}, until=lambda b: b["progress"]["trials_finished"] > 0
    )

    entered, release = threading.Event(), threading.Event()
    real_validate = mission_service.validate_scenario

    def slow_validate(scenario: Any, **kwargs: Any) -> None:
        if scenario.name == "held":
            entered.set()
            assert release.wait(timeout=300), "the test never released the validation"
        real_validate(scenario, **kwargs)

    monkeypatch.setattr(mission_service, "validate_scenario", slow_validate)
    with ThreadPoolExecutor(max_workers=1) as pool:
        held = pool.submit(embedded_client.post, "/missions", json=small_scenario(name="held"))
        assert entered.wait(timeout=60)
        try:
            progress_before = embedded_client.get(f"/missions/{planning}").json()["progress"][
                "trials_finished"
            ]
            for path in (f"/missions/{planning}", "/missions", "/profiles", "/readyz"):
                response = embedded_client.get(path)
                assert response.status_code == 200, (path, response.text)
            other = embedded_client.post("/missions", json=small_scenario(name="other"))
            assert other.status_code == 202, other.text
            assert not held.done()
            # The planning mission records its next trial while the validation is still held.
            wait_for_status(
                embedded_client,
                planning,
                {"running"},
                until=lambda b: b["progress"]["trials_finished"] > progress_before,
            )
            assert not held.done()
        finally:
            release.set()
        accepted = held.result(timeout=120)
        assert accepted.status_code == 202
    canceled = embedded_client.post(f"/missions/{planning}/cancel")
    assert canceled.status_code == 202
    final = wait_for_status(embedded_client, planning, {"canceled", "succeeded", "failed"})
    assert final["status"] in {"canceled", "succeeded"}, final
    assert final["error"] is None
    for mission_id in (other.json()["id"], accepted.json()["id"]):
        wait_for_status(embedded_client, mission_id, {"succeeded"})


def test_the_long_thin_area_of_the_issue_is_refused_before_any_work(embedded_client: TestClient) -> None:
    """749 bytes that took 45 s to validate: a 500,000 x 1-cell area with 8 far obstacles."""
    body = small_scenario(
        name="thin",
        area={"width_m": 5_000_000, "height_m": 10},
        obstacles=[{"x_m": 4_990_000 - 1000 * i, "y_m": 0, "width_m": 10, "height_m": 10} for i in range(8)],
    )
    response = embedded_client.post("/missions", json=body)
    assert response.status_code == 422, response.text
    [issue] = response.json()["errors"]
    # The grid of the area at this cell size is what is too large.
    assert issue["pointer"] == "/cell_size_m"
    assert "limit" in issue["detail"]
    assert embedded_client.get("/missions").json()["items"] == []
