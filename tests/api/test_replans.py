"""Replanning through the service (issue 10): POST /missions/{id}/replans answers like POST
/missions (202, Location, the new mission's status document), the replan is a mission linked to
its parent, the parent lists its replans, and a bad report gets a 422 naming the field."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from tests.conftest import FINISHED, TEST_ORIGIN, small_scenario, wait_for_status


def corridor() -> dict[str, Any]:
    """A 6 x 1 corridor of 10 m cells, 6 instants: one wheeled robot from the west end explores it
    all in 5 moves; 3 are available."""
    return small_scenario(
        area={"width_m": 60, "height_m": 10, "origin": dict(TEST_ORIGIN)},
        exploration_rate=1.0,
        target_response_time_s=60,
        fleet={"profile": "wheeled", "available": 3},
    )


def _parent(client: TestClient) -> tuple[str, dict[str, Any]]:
    mission_id = client.post("/missions", json=corridor()).json()["id"]
    assert wait_for_status(client, mission_id, FINISHED)["status"] == "succeeded"
    return mission_id, client.get(f"/missions/{mission_id}/plan").json()


def _robot_paths(client: TestClient, mission_id: str) -> list[dict[str, Any]]:
    document = client.get(f"/missions/{mission_id}/plan.geojson")
    assert document.status_code == 200, document.text
    return [f for f in document.json()["features"] if f["properties"]["kind"] == "robot_path"]


def _fields(response: Any) -> dict[str, str]:
    assert response.status_code == 422, response.text
    return {e["pointer"].strip("/").replace("/", "."): e["detail"] for e in response.json()["errors"]}


def test_a_replan_continues_the_mission(broker_client: TestClient) -> None:
    parent_id, parent = _parent(broker_client)
    assert parent["fleet_size"] == 1
    robot = parent["robots"][0]
    at = robot["path"][2]
    report = {
        "elapsed_s": 20,
        "robots": [
            {
                "robot_id": 1,
                "status": "active",
                "x_m": at["x_m"],
                "y_m": at["y_m"],
                "battery_j": robot["battery_j"][2],
            }
        ],
        "explored_cells": "as_planned",
    }
    created = broker_client.post(f"/missions/{parent_id}/replans", json=report)
    assert created.status_code == 202, created.text
    child = created.json()
    assert created.headers["Location"] == f"/missions/{child['id']}"
    assert child["parent_id"] == parent_id and child["status"] == "queued"
    done = wait_for_status(broker_client, child["id"], FINISHED)
    assert done["status"] == "succeeded", done
    plan = broker_client.get(f"/missions/{child['id']}/plan").json()
    assert plan["status"] == "optimal"
    assert plan["replan"]["continuing"] == [1] and plan["replan"]["added"] == []
    assert plan["completion_s"] == parent["completion_s"]
    first = plan["robots"][0]["path"][0]
    assert (first["x_m"], first["y_m"], first["time_s"]) == (at["x_m"], at["y_m"], 20)
    # The GeoJSON of the replan: the continuing robot's path starts where it was reported, at the
    # replan's first instant (the parent's instant 3), with the parent's id.
    paths = _robot_paths(broker_client, child["id"])
    assert [f["properties"]["robot_id"] for f in paths] == [1]
    parent_paths = _robot_paths(broker_client, parent_id)
    assert paths[0]["geometry"]["coordinates"] == parent_paths[0]["geometry"]["coordinates"][2:]
    assert paths[0]["properties"]["instants"] == [p["instant"] for p in plan["robots"][0]["path"]]
    listed = broker_client.get(f"/missions/{parent_id}/replans").json()
    assert [m["id"] for m in listed] == [child["id"]]
    assert (
        broker_client.get(f"/missions/{parent_id}").json()["links"]["replans"]
        == f"/missions/{parent_id}/replans"
    )

    # The robot lost: reinforcements from the start cannot reach the far cells in time, and the
    # answer says so with the best the rest of the fleet can do.
    lost = {"elapsed_s": 20, "robots": [{"robot_id": 1, "status": "lost"}], "reinforcements": True}
    second = broker_client.post(f"/missions/{parent_id}/replans", json=lost).json()
    assert wait_for_status(broker_client, second["id"], FINISHED)["status"] == "succeeded"
    plan = broker_client.get(f"/missions/{second['id']}/plan").json()
    assert plan["status"] == "infeasible"
    assert plan["replan"]["lost"] == [1] and sorted(r["robot_id"] for r in plan["robots"]) == [2, 3]
    paths = _robot_paths(broker_client, second["id"])
    assert sorted(f["properties"]["robot_id"] for f in paths) == [2, 3]
    start = parent_paths[0]["geometry"]["coordinates"][0]
    assert all(f["geometry"]["coordinates"][0] == start for f in paths)  # sent from the start
    assert len(broker_client.get(f"/missions/{parent_id}/replans").json()) == 2


def test_bad_reports_name_the_field(broker_client: TestClient) -> None:
    parent_id, _ = _parent(broker_client)
    good = {"robot_id": 1, "status": "active", "x_m": 5, "y_m": 5, "battery_j": 100}
    cases = [
        (
            {"elapsed_s": 20, "robots": [{**good, "robot_id": 9}]},
            "robots.0.robot_id",
            "no robot 9 in the plan",
        ),
        ({"elapsed_s": 20, "robots": [{**good, "x_m": 95}]}, "robots.0", "outside the area"),
        (
            {"elapsed_s": 20, "robots": [{**good, "battery_j": 1e9}]},
            "robots.0.battery_j",
            "above the capacity",
        ),
        ({"elapsed_s": 55, "robots": [good]}, "elapsed_s", "after the last instant of the plan (50 s)"),
        ({"elapsed_s": 20, "robots": [{"robot_id": 1, "status": "active"}]}, "robots.0", "battery_j"),
        (
            {"elapsed_s": 20, "robots": [good], "explored_cells": [[9, 0]]},
            "explored_cells.0",
            "not a free cell",
        ),
    ]
    for body, field, words in cases:
        fields = _fields(broker_client.post(f"/missions/{parent_id}/replans", json=body))
        assert words in fields.get(field, ""), (field, fields)
    assert broker_client.get(f"/missions/{parent_id}/replans").json() == []
    # A mission without a plan cannot be replanned; an unknown one is a 404.
    from tests.conftest import slow_scenario

    running = broker_client.post("/missions", json=slow_scenario()).json()["id"]
    fields = _fields(
        broker_client.post(f"/missions/{running}/replans", json={"elapsed_s": 0, "robots": [good]})
    )
    assert "has no plan to replan" in fields["robots"]
    assert broker_client.post(f"/missions/{running}/cancel").status_code == 202
    unknown = broker_client.post(
        "/missions/00000000-0000-0000-0000-000000000000/replans", json={"elapsed_s": 0, "robots": [good]}
    )
    assert unknown.status_code == 404


def test_a_replan_with_an_idempotency_key_is_stored_once(broker_client: TestClient) -> None:
    parent_id, _ = _parent(broker_client)
    report = {"elapsed_s": 10, "robots": [{"robot_id": 1, "status": "lost"}], "reinforcements": True}
    key = {"Idempotency-Key": "replan-1"}
    first = broker_client.post(f"/missions/{parent_id}/replans", json=report, headers=key)
    assert first.status_code == 202, first.text
    assert "Idempotent-Replayed" not in first.headers
    again = broker_client.post(
        f"/missions/{parent_id}/replans", json=dict(reversed(report.items())), headers=key
    )
    assert again.status_code == 202, again.text
    assert again.headers["Idempotent-Replayed"] == "true"
    assert again.json()["id"] == first.json()["id"]
    assert [m["id"] for m in broker_client.get(f"/missions/{parent_id}/replans").json()] == [
        first.json()["id"]
    ]
    # The key with another report, or for a new mission, is refused and stores nothing.
    other = broker_client.post(
        f"/missions/{parent_id}/replans", json={**report, "elapsed_s": 20}, headers=key
    )
    assert other.status_code == 422, other.text
    assert other.json()["type"] == "urn:sarplan:problem:idempotency-key-reused"
    mission = broker_client.post("/missions", json=corridor(), headers=key)
    assert mission.status_code == 422, mission.text
    assert len(broker_client.get(f"/missions/{parent_id}/replans").json()) == 1
    assert wait_for_status(broker_client, first.json()["id"], FINISHED)["status"] == "succeeded"
