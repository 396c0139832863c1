"""Mission resource behaviour on PostgreSQL + Redis + Celery: idempotency, cancel, unknown ids,
plans before they are ready, pagination."""

from __future__ import annotations

import threading
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.main import PAGE_THREADS
from app.api.routes import missions as missions_route
from tests.conftest import FINISHED, load_scenario, slow_scenario, small_scenario, wait_for_status
from tests.faults.procs import wait_until

UNKNOWN = "00000000-0000-4000-8000-000000000000"


def test_same_idempotency_key_and_body_returns_the_original_mission(
    broker_client: TestClient,
) -> None:
    body = small_scenario()
    first = broker_client.post("/missions", json=body, headers={"Idempotency-Key": "abc-1"})
    # Same document, other key order: the same request.
    reordered = dict(reversed(list(body.items())))
    again = broker_client.post("/missions", json=reordered, headers={"Idempotency-Key": "abc-1"})
    assert first.status_code == again.status_code == 202
    assert again.json()["id"] == first.json()["id"]
    assert again.headers["Idempotent-Replayed"] == "true"
    assert "Idempotent-Replayed" not in first.headers
    assert len(broker_client.get("/missions").json()["items"]) == 1


def test_same_idempotency_key_with_another_body_is_rejected(broker_client: TestClient) -> None:
    first = broker_client.post("/missions", json=small_scenario(), headers={"Idempotency-Key": "abc-2"})
    other = broker_client.post(
        "/missions",
        json=small_scenario(exploration_rate=0.6),
        headers={"Idempotency-Key": "abc-2"},
    )
    assert other.status_code == 422
    assert other.headers["content-type"] == "application/problem+json"
    assert first.json()["id"] not in other.text  # the key may be another client's by mistake
    assert other.json() == {
        "type": "urn:sarplan:problem:idempotency-key-reused",
        "title": "Idempotency-Key reused with a different request",
        "status": 422,
        "detail": "this Idempotency-Key was first used with a different request body; use a new "
        "key for a new mission",
        "instance": "/missions",
    }


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("GET", f"/missions/{UNKNOWN}"),
        ("GET", f"/missions/{UNKNOWN}/plan"),
        ("GET", f"/missions/{UNKNOWN}/plan.geojson"),
        ("POST", f"/missions/{UNKNOWN}/cancel"),
    ],
)
def test_unknown_mission_is_404(broker_client: TestClient, method: str, path: str) -> None:
    response = broker_client.request(method, path)
    assert response.status_code == 404
    assert response.headers["content-type"] == "application/problem+json"
    assert response.json() == {
        "type": "urn:sarplan:problem:not-found",
        "title": "Not found",
        "status": 404,
        "detail": f"no mission with id '{UNKNOWN}'",
        "instance": path,
    }


def test_cancel_while_running_keeps_the_trials_found_so_far(broker_client: TestClient) -> None:
    mission_id = broker_client.post("/missions", json=slow_scenario()).json()["id"]
    running = wait_for_status(
        broker_client,
        mission_id,
        {"running"},
        timeout_s=60,
        until=lambda m: m["progress"]["trials_finished"] >= 6 and m["progress"]["trying_fleet_size"] == 7,
    )
    # Fleet sizes 1-6 fall to the counting bounds (the transit bound among them); 7 is solving.
    assert [t["outcome"] for t in running["progress"]["trials"][:6]] == ["infeasible_by_bound"] * 6

    plan = broker_client.get(f"/missions/{mission_id}/plan")
    assert plan.status_code == 409
    assert plan.headers["Retry-After"] == "2"
    assert plan.json()["type"] == "urn:sarplan:problem:not-ready"

    cancel = broker_client.post(f"/missions/{mission_id}/cancel")
    assert cancel.status_code == 202
    assert cancel.json()["status"] == "canceling"

    done = wait_for_status(broker_client, mission_id, FINISHED, timeout_s=30)
    assert done["status"] == "canceled"
    trials = done["progress"]["trials"]
    # It stopped at the next trial: far from all sixteen fleet sizes.
    assert 6 <= len(trials) < 16
    assert [t["fleet_size"] for t in trials] == list(range(1, len(trials) + 1))
    assert done["progress"]["trying_fleet_size"] is None
    after = broker_client.get(f"/missions/{mission_id}/plan")
    assert after.status_code == 409
    assert after.json()["detail"] == f"mission {mission_id} ended canceled; it has no plan"
    assert "Retry-After" not in after.headers
    again = broker_client.post(f"/missions/{mission_id}/cancel")
    assert again.status_code == 409
    assert again.json()["detail"] == f"mission {mission_id} is canceled and cannot be canceled"


def test_plan_of_an_unfinished_mission_is_409_with_retry_after(broker_client: TestClient) -> None:
    mission_id = broker_client.post("/missions", json=slow_scenario()).json()["id"]
    for path in (f"/missions/{mission_id}/plan", f"/missions/{mission_id}/plan.geojson"):
        response = broker_client.get(path)
        assert response.status_code == 409
        assert response.headers["Retry-After"] == "2"
        assert response.json()["title"] == "Not ready yet"
    assert broker_client.post(f"/missions/{mission_id}/cancel").status_code == 202
    wait_for_status(broker_client, mission_id, FINISHED, timeout_s=30)


def test_geojson_of_a_scenario_without_origin_says_so(broker_client: TestClient) -> None:
    body = small_scenario(area={"width_m": 30, "height_m": 30})
    mission_id = broker_client.post("/missions", json=body).json()["id"]
    assert wait_for_status(broker_client, mission_id, FINISHED)["status"] == "succeeded"
    response = broker_client.get(f"/missions/{mission_id}/plan.geojson")
    assert response.status_code == 409
    assert response.json()["type"] == "urn:sarplan:problem:georeference"
    assert broker_client.get(f"/missions/{mission_id}/plan").status_code == 200


def test_list_is_newest_first_paginated_and_filtered(broker_client: TestClient) -> None:
    ids = [broker_client.post("/missions", json=small_scenario(name=f"m{i}")).json()["id"] for i in range(5)]
    for mission_id in ids:
        wait_for_status(broker_client, mission_id, FINISHED)

    seen: list[str] = []
    cursor = None
    pages = 0
    while True:
        params: dict[str, str | int] = {"limit": 2}
        if cursor:
            params["cursor"] = cursor
        page = broker_client.get("/missions", params=params).json()
        seen += [m["id"] for m in page["items"]]
        pages += 1
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert seen == list(reversed(ids))
    assert pages == 3

    succeeded = broker_client.get("/missions", params={"status": "succeeded"}).json()
    assert [m["id"] for m in succeeded["items"]] == list(reversed(ids))
    one = broker_client.get(f"/missions/{ids[0]}").json()
    assert succeeded["items"][-1] == one
    assert one["result"]["feasible"] is True
    assert broker_client.get("/missions", params={"status": "queued"}).json() == {
        "items": [],
        "next_cursor": None,
    }


def test_bad_list_parameters_are_problems(broker_client: TestClient) -> None:
    bad_status = broker_client.get("/missions", params={"status": "sleeping"})
    assert bad_status.status_code == 422
    assert bad_status.headers["content-type"] == "application/problem+json"
    assert bad_status.json()["errors"] == [
        {
            "parameter": "status",
            "detail": "Input should be 'queued', 'running', 'succeeded', 'failed', 'canceling' or 'canceled'",
        }
    ]
    zero = broker_client.get("/missions", params={"limit": 0})
    assert zero.json()["errors"] == [
        {"parameter": "limit", "detail": "Input should be greater than or equal to 1"}
    ]
    cursor = broker_client.get("/missions", params={"cursor": "not-a-cursor"})
    assert cursor.status_code == 400
    reason = "it is not the base64 JSON [time, id] of a listed row"
    assert cursor.json()["detail"] == f"cursor 'not-a-cursor' is not one this service issued: {reason}"
    assert cursor.json()["errors"] == [{"parameter": "cursor", "detail": reason}]


def test_post_returns_the_paper_example_unchanged_name(broker_client: TestClient) -> None:
    response = broker_client.post("/missions", json=load_scenario("paper-50x50-quadruped"))
    assert response.json()["name"] == "paper-50x50-quadruped"
    assert response.json()["profile"] == "quadruped"
    wait_for_status(broker_client, response.json()["id"], FINISHED)


def test_list_pages_are_built_two_at_a_time(
    broker_client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Six clients list at once: two pages are built (in request threads), the other four wait
    their turn off the GIL instead of taking it from every other request (PAGE_THREADS)."""
    inside: list[int] = []
    peak = [0]
    lock = threading.Lock()
    release = threading.Event()
    real = missions_route.service.list_mission_rows

    def held(*args: Any, **kwargs: Any) -> Any:
        with lock:
            inside.append(1)
            peak[0] = max(peak[0], len(inside))
        release.wait(30)
        with lock:
            inside.pop()
        return real(*args, **kwargs)

    monkeypatch.setattr(missions_route.service, "list_mission_rows", held)
    limiter = broker_client.app.state.page_threads  # type: ignore[attr-defined]
    answers: list[int] = []
    threads = [
        threading.Thread(target=lambda: answers.append(broker_client.get("/missions").status_code))
        for _ in range(6)
    ]
    for thread in threads:
        thread.start()
    try:
        wait_until(
            lambda: len(inside) == PAGE_THREADS and limiter.statistics().tasks_waiting == 6 - PAGE_THREADS,
            timeout_s=30,
            message="two pages being built and four waiting",
        )
    finally:
        release.set()
    for thread in threads:
        thread.join(30)
    assert answers == [200] * 6
    assert peak[0] == PAGE_THREADS == 2
