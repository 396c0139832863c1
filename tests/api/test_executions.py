"""Executions through the service (issue 21): start one on a succeeded plan, post reports (all
or none, idempotent by robot and seq, late ones kept in time order), read the execution against
its plan with its alerts, acknowledge them, replan from the field and adopt the replan, export the
trails, and a robot key that may post reports and nothing else."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.conftest import FINISHED, TEST_ORIGIN, small_scenario, wait_for_status


def block() -> dict[str, Any]:
    """A 4 x 3 block of 10 m cells, one wheeled robot of 3 explores 80 % of it."""
    return small_scenario(
        area={"width_m": 40, "height_m": 30, "origin": dict(TEST_ORIGIN)},
        exploration_rate=0.8,
        target_response_time_s=150,
        fleet={"profile": "wheeled", "available": 3},
    )


def _planned(client: TestClient) -> tuple[str, dict[str, Any]]:
    mission_id = client.post("/missions", json=block()).json()["id"]
    assert wait_for_status(client, mission_id, FINISHED)["status"] == "succeeded"
    return mission_id, client.get(f"/missions/{mission_id}/plan").json()


def _start(client: TestClient, mission_id: str, **body: Any) -> dict[str, Any]:
    response = client.post(f"/missions/{mission_id}/executions", json=body)
    assert response.status_code == 201, response.text
    assert response.headers["Location"] == f"/executions/{response.json()['id']}"
    return dict(response.json())


def _on_plan(plan: dict[str, Any], robot: dict[str, Any], k: int, seq: int) -> dict[str, Any]:
    point = robot["path"][k]
    return {
        "robot_id": robot["robot_id"],
        "seq": seq,
        "t_s": point["time_s"],
        "x_m": point["x_m"],
        "y_m": point["y_m"],
        "battery": {"charge_j": robot["battery_j"][k]},
        "state": "exploring",
    }


def _pointers(response: Any) -> set[str]:
    assert response.status_code == 422, response.text
    return {e["pointer"] for e in response.json()["errors"]}


BOTH = pytest.mark.parametrize("mode", ["embedded_client", "broker_client"])
"""SQLite in embedded mode, PostgreSQL with a Celery worker in broker mode."""


@BOTH
def test_reports_are_stored_all_or_none_and_idempotent(mode: str, request: pytest.FixtureRequest) -> None:
    client: TestClient = request.getfixturevalue(mode)
    mission_id, plan = _planned(client)
    t0 = datetime.now(UTC) - timedelta(seconds=100)
    execution = _start(client, mission_id, started_at=t0.isoformat())
    eid = execution["id"]
    assert execution["plan_mission_id"] == mission_id and execution["status"] == "active"
    # A second active execution of the mission is refused.
    assert client.post(f"/missions/{mission_id}/executions", json={}).status_code == 409
    robot = plan["robots"][0]
    good = [_on_plan(plan, robot, k, seq=k) for k in range(3)]
    bad = [
        *good,
        {**good[0], "seq": 10, "robot_id": 9},
        {**good[0], "seq": 11, "x_m": 500.0},
        {**good[0], "seq": 12, "t_s": 200.0},
        {**good[0], "seq": 13, "battery": {"charge_j": 1e9}},
    ]
    refused = client.post(f"/executions/{eid}/reports", json={"reports": bad})
    assert _pointers(refused) == {
        "/reports/3/robot_id",
        "/reports/4/x_m",
        "/reports/5/t_s",
        "/reports/6/battery/charge_j",
    }
    assert client.get(f"/executions/{eid}/reports").json()["items"] == []  # nothing of it stored
    # The good ones, sent late-first: kept in time order; sent again: duplicates.
    stored = client.post(f"/executions/{eid}/reports", json={"reports": good[::-1]})
    assert stored.status_code == 200, stored.text
    assert stored.json()["stored"] == 3 and stored.json()["duplicates"] == 0
    again = client.post(f"/executions/{eid}/reports", json={"reports": good}).json()
    assert again["stored"] == 0 and again["duplicates"] == 3
    listed = client.get(f"/executions/{eid}/reports").json()["items"]
    assert [r["seq"] for r in listed] == [0, 1, 2]
    # The same (robot, seq) with other content is refused, naming it.
    changed = {**good[1], "battery": {"percent": 10}}
    assert _pointers(client.post(f"/executions/{eid}/reports", json={"reports": [changed]})) == {
        "/reports/0/seq"
    }
    # Paging and filters.
    page = client.get(f"/executions/{eid}/reports", params={"limit": 2}).json()
    assert len(page["items"]) == 2 and page["next_cursor"]
    rest = client.get(f"/executions/{eid}/reports", params={"limit": 2, "cursor": page["next_cursor"]}).json()
    assert [r["seq"] for r in rest["items"]] == [2] and rest["next_cursor"] is None
    since = client.get(f"/executions/{eid}/reports", params={"since": good[2]["t_s"]}).json()["items"]
    assert [r["seq"] for r in since] == [2]


@BOTH
def test_the_execution_against_its_plan_alerts_and_a_field_replan(
    mode: str, request: pytest.FixtureRequest
) -> None:
    client: TestClient = request.getfixturevalue(mode)
    mission_id, plan = _planned(client)
    robot = plan["robots"][0]
    k = 3
    t_k = robot["path"][k]["time_s"]
    t0 = datetime.now(UTC) - timedelta(seconds=t_k + 1)
    eid = _start(client, mission_id, started_at=t0.isoformat())["id"]
    reports = [_on_plan(plan, robot, i, seq=i) for i in range(k + 1)]
    assert client.post(f"/executions/{eid}/reports", json={"reports": reports}).json()["alerts"] == []
    live = client.get(f"/executions/{eid}")
    assert (
        live.headers["cache-control"] == "no-store" and "etag" not in live.headers
    )  # changes with the clock
    now = live.json()
    me = now["now"]["robots"][0]
    assert me["robot_id"] == robot["robot_id"] and me["behind_epochs"] == 0
    assert me["battery_planned_j"] == pytest.approx(robot["battery_j"][k])
    assert me["actual"]["col"] == robot["path"][k]["col"]
    assert now["now"]["explored_cells"] == len({(p["col"], p["row"]) for p in robot["path"][: k + 1]})
    assert now["alerts"] == [] and now["replan_suggested"] is False
    # The robot is lost: one alert, once, and a replan is suggested.
    lost = {**reports[-1], "seq": 99, "t_s": t_k + 0.5, "state": "lost"}
    raised = client.post(f"/executions/{eid}/reports", json={"reports": [lost]}).json()["alerts"]
    assert [(a["kind"], a["robot_id"], a["breaks_plan"]) for a in raised] == [
        ("lost", robot["robot_id"], True)
    ]
    now = client.get(f"/executions/{eid}").json()
    assert now["replan_suggested"] is True
    assert [a["kind"] for a in now["alerts"]].count("lost") == 1
    alert_id = next(a["id"] for a in now["alerts"] if a["kind"] == "lost")
    acked = client.post(f"/executions/{eid}/alerts/{alert_id}/ack")
    assert acked.status_code == 200 and acked.json()["acknowledged_at"] is not None
    # Replan from the field: the lost robot is replaced from the launch point.
    created = client.post(
        f"/missions/{mission_id}/replans", json={"from_execution": eid, "reinforcements": True}
    )
    assert created.status_code == 202, created.text
    replan_id = created.json()["id"]
    assert wait_for_status(client, replan_id, FINISHED)["status"] == "succeeded"
    replan = client.get(f"/missions/{replan_id}/plan").json()
    assert replan["replan"]["lost"] == [robot["robot_id"]]
    assert replan["replan"]["elapsed_s"] == pytest.approx(t_k + 0.5)
    adopted = client.post(f"/executions/{eid}/adopt", json={"mission_id": replan_id})
    assert adopted.status_code == 200, adopted.text
    assert adopted.json()["plan_mission_id"] == replan_id
    now = client.get(f"/executions/{eid}").json()
    assert now["replan_suggested"] is False  # the lost alert was before the replan was adopted
    assert now["links"]["plan"] == f"/missions/{replan_id}/plan"
    # Trails.
    trails = client.get(f"/executions/{eid}/trails.geojson")
    assert trails.status_code == 200 and trails.headers["content-type"].startswith("application/geo+json")
    assert trails.json()["features"][0]["properties"]["robot_id"] == robot["robot_id"]
    csv_rows = client.get(f"/executions/{eid}/trails.csv").text.strip().splitlines()
    assert len(csv_rows) == 1 + len(reports) + 1
    ended = client.post(f"/executions/{eid}/end").json()
    assert ended["status"] == "ended"
    late = {**reports[-1], "seq": 100}
    assert client.post(f"/executions/{eid}/reports", json={"reports": [late]}).status_code == 409


def test_a_replan_that_is_not_of_the_plan_followed_is_not_adopted(embedded_client: TestClient) -> None:
    client = embedded_client
    mission_id, _ = _planned(client)
    other_id, _ = _planned(client)
    eid = _start(client, mission_id)["id"]
    response = client.post(f"/executions/{eid}/adopt", json={"mission_id": other_id})
    assert _pointers(response) == {"/mission_id"}
    assert _pointers(client.post(f"/executions/{eid}/adopt", json={"mission": other_id})) >= {
        "/mission",
        "/mission_id",
    }
    assert client.get("/executions/nope").status_code == 404


def test_a_robot_key_posts_reports_and_nothing_else(
    embedded_client: TestClient, embedded_settings: Any
) -> None:
    from app.db.engine import make_engine
    from app.services.keys import create_key

    client = embedded_client
    mission_id, plan = _planned(client)
    eid = _start(client, mission_id)["id"]
    engine = make_engine(embedded_settings.database_url)
    admin = create_key(engine, tenant="default", role="admin", label="admin").key
    robot_key = create_key(engine, tenant="default", role="robot", label="gateway").key
    as_robot = {"Authorization": f"Bearer {robot_key}"}
    report = {**_on_plan(plan, plan["robots"][0], 0, seq=1), "t_s": 0.0}
    stored = client.post(f"/executions/{eid}/reports", json={"reports": [report]}, headers=as_robot)
    assert stored.status_code == 200, stored.text
    for method, url in [
        ("GET", f"/executions/{eid}"),
        ("GET", f"/executions/{eid}/reports"),
        ("GET", f"/missions/{mission_id}"),
        ("POST", f"/executions/{eid}/end"),
        ("POST", "/missions"),
    ]:
        assert client.request(method, url, headers=as_robot, json={}).status_code == 403, url
    viewer = create_key(engine, tenant="default", role="viewer", label="v").key
    refused = client.post(
        f"/executions/{eid}/reports",
        json={"reports": [report]},
        headers={"Authorization": f"Bearer {viewer}"},
    )
    assert refused.status_code == 403 and "robot, operator or admin" in refused.json()["detail"]
    assert client.get(f"/executions/{eid}", headers={"Authorization": f"Bearer {admin}"}).status_code == 200
