"""Mixed fleets and launch points through the service (issue 10): the composition, each robot's
profile and launch point in the JSON and the GeoJSON, stored profiles in a mix, and 422s that
name the field."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from tests.api.test_profiles import TINY
from tests.conftest import FINISHED, TEST_ORIGIN, small_scenario, wait_for_status


def corridor(**changes: Any) -> dict[str, Any]:
    """A 6 x 1 corridor of 10 m cells, 6 instants: one robot from an end explores 6 cells; the
    target (all 6 cells) needs two robots from one end, or one from each end."""
    data = small_scenario(
        area={"width_m": 60, "height_m": 10, "origin": dict(TEST_ORIGIN)},
        exploration_rate=1.0,
        target_response_time_s=30,  # 3 instants: 3 cells per robot from its start
        start=None,
        launch_points=[{"name": "west", "x_m": 5, "y_m": 5}, {"name": "east", "x_m": 55, "y_m": 5}],
        fleet={
            "mix": [
                {"profile": "wheeled", "available": 2, "cost": 1},
                {"profile": "quadruped", "available": 2, "cost": 3},
            ],
            "objective": "robots",
        },
    )
    data.update(changes)
    return data


def test_a_mixed_fleet_from_two_launch_points(broker_client: TestClient) -> None:
    body = corridor()
    created = broker_client.post("/missions", json=body)
    assert created.status_code == 202, created.text
    mission_id = created.json()["id"]
    done = wait_for_status(broker_client, mission_id, FINISHED)
    assert done["status"] == "succeeded", done
    assert done["profile"] == "wheeled, quadruped"
    plan = broker_client.get(f"/missions/{mission_id}/plan").json()
    # 3 instants: each robot explores its launch cell's two neighbours along the corridor at
    # most, so two robots, one from each end, and the cheaper kind.
    assert plan["status"] == "optimal", plan["message"]
    assert plan["fleet_size"] == 2
    assert [(c["profile"], c["count"]) for c in plan["composition"]] == [("wheeled", 2), ("quadruped", 0)]
    assert plan["total_cost"] == 2.0
    assert plan["profile"] is None and [p["name"] for p in plan["profiles"]] == ["wheeled", "quadruped"]
    assert sorted(r["launch_point"] for r in plan["robots"]) == ["east", "west"]
    assert {r["profile"] for r in plan["robots"]} == {"wheeled"}
    assert plan["start"] is None
    assert [(p["name"], p["robots"]) for p in plan["launch_points"]] == [("west", 1), ("east", 1)]
    first = next(t for t in plan["trials"] if t["outcome"] == "optimal")
    assert first["composition"] == [2, 0] and first["cost"] == 2.0

    geo = broker_client.get(f"/missions/{mission_id}/plan.geojson").json()
    kinds = [f["properties"]["kind"] for f in geo["features"]]
    assert "start" not in kinds and kinds.count("launch_point") == 2
    paths = [f for f in geo["features"] if f["properties"]["kind"] == "robot_path"]
    assert {p["properties"]["profile"] for p in paths} == {"wheeled"}
    assert sorted(p["properties"]["launch_point"] for p in paths) == ["east", "west"]
    assert geo["mission"]["composition"][0]["count"] == 2


def test_the_cost_objective_and_a_launch_limit(broker_client: TestClient) -> None:
    # With at most one robot at the west end the wheeled pair still fits (one per end).
    # A quadruped costs 3, a wheeled robot 1 here, so both objectives pick two wheeled robots;
    # make the wheeled robots dear and "cost" picks quadrupeds while "robots" ties on size and
    # picks the cheaper composition too.
    mix = [
        {"profile": "wheeled", "available": 2, "cost": 5},
        {"profile": "quadruped", "available": 2, "cost": 3},
    ]
    points = [{"name": "west", "x_m": 5, "y_m": 5, "max_robots": 1}, {"name": "east", "x_m": 55, "y_m": 5}]
    body = corridor(fleet={"mix": mix, "objective": "cost"}, launch_points=points)
    mission_id = broker_client.post("/missions", json=body).json()["id"]
    assert wait_for_status(broker_client, mission_id, FINISHED)["status"] == "succeeded"
    plan = broker_client.get(f"/missions/{mission_id}/plan").json()
    assert plan["objective"] == "cost"
    assert [(c["profile"], c["count"]) for c in plan["composition"]] == [("wheeled", 0), ("quadruped", 2)]
    assert plan["total_cost"] == 6.0
    assert [(p["name"], p["robots"]) for p in plan["launch_points"]] == [("west", 1), ("east", 1)]


def test_a_mix_with_a_stored_profile(broker_client: TestClient) -> None:
    assert broker_client.post("/profiles", json=TINY).status_code == 201
    mix = [{"profile": "tiny", "available": 2}, {"profile": "wheeled", "available": 1, "cost": 2}]
    body = corridor(fleet={"mix": mix})
    mission_id = broker_client.post("/missions", json=body).json()["id"]
    done = wait_for_status(broker_client, mission_id, FINISHED)
    assert done["status"] == "succeeded", done
    plan = broker_client.get(f"/missions/{mission_id}/plan").json()
    assert [p["name"] for p in plan["profiles"]] == ["tiny", "wheeled"]
    assert plan["composition"][0]["count"] + plan["composition"][1]["count"] == plan["fleet_size"]


def test_a_stored_profile_in_an_active_mix_cannot_be_deleted(broker_client: TestClient) -> None:
    from tests.conftest import slow_scenario

    assert broker_client.post("/profiles", json={**TINY, "name": "mixer"}).status_code == 201
    body = slow_scenario()
    body["fleet"] = {"mix": [{"profile": "quadruped", "available": 8}, {"profile": "mixer", "available": 1}]}
    mission_id = broker_client.post("/missions", json=body).json()["id"]
    wait_for_status(broker_client, mission_id, {"running"})
    assert broker_client.delete("/profiles/mixer").status_code == 409
    assert broker_client.post(f"/missions/{mission_id}/cancel").status_code == 202
    wait_for_status(broker_client, mission_id, FINISHED, timeout_s=60)
    assert broker_client.delete("/profiles/mixer").status_code == 204


def _problem_fields(response: Any) -> dict[str, str]:
    """The 422's errors by field, as dotted paths (the problem document gives JSON pointers)."""
    assert response.status_code == 422, response.text
    return {e["pointer"].strip("/").replace("/", "."): e["detail"] for e in response.json()["errors"]}


def test_bad_mixes_and_launch_points_name_the_field(broker_client: TestClient) -> None:
    both = corridor(start={"x_m": 5, "y_m": 5})
    assert "launch_points" in _problem_fields(broker_client.post("/missions", json=both))

    twice = corridor(
        fleet={"mix": [{"profile": "wheeled", "available": 1}, {"profile": "wheeled", "available": 2}]}
    )
    fields = _problem_fields(broker_client.post("/missions", json=twice))
    assert "already entry 0" in fields["fleet.mix.1.profile"]

    unknown = corridor(
        fleet={"mix": [{"profile": "wheeled", "available": 1}, {"profile": "hovercraft", "available": 2}]}
    )
    fields = _problem_fields(broker_client.post("/missions", json=unknown))
    assert fields["fleet.mix.1.profile"].startswith("unknown energy profile 'hovercraft'")

    outside = corridor(launch_points=[{"x_m": 5, "y_m": 5}, {"x_m": 95, "y_m": 5}])
    fields = _problem_fields(broker_client.post("/missions", json=outside))
    assert fields["launch_points.1"] == "(95, 5) m is outside the area"

    same_cell = corridor(launch_points=[{"x_m": 5, "y_m": 5}, {"x_m": 6, "y_m": 4}])
    fields = _problem_fields(broker_client.post("/missions", json=same_cell))
    assert "as launch point 0" in fields["launch_points.1"]

    names = corridor(launch_points=[{"name": "a", "x_m": 5, "y_m": 5}, {"name": "a", "x_m": 55, "y_m": 5}])
    assert (
        "already the name"
        in _problem_fields(broker_client.post("/missions", json=names))["launch_points.1.name"]
    )

    no_cost = corridor(fleet={"mix": [{"profile": "wheeled", "available": 1, "cost": 0}]})
    assert "fleet.mix.0.cost" in _problem_fields(broker_client.post("/missions", json=no_cost))
    assert broker_client.get("/missions").json()["items"] == []
