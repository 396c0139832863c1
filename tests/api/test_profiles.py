"""Energy profiles in SQL: the seeded paper profiles are read-only, custom ones are validated,
and a profile in use by an active mission cannot be deleted."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from app.planner import EnergyProfile, builtin_profiles
from tests.conftest import FINISHED, slow_scenario, small_scenario, wait_for_status

TINY: dict[str, Any] = {
    "name": "tiny",
    "rx_w": 1.0,
    "tx_w": 1.0,
    "sensing_w": 3.0,
    "idle_w": 1.0,
    "motion_w_at_mps": [[1.0, 2.0]],
    "battery_j": 4000.0,
    "max_speed_mps": 2.0,
}


def public(profile: dict[str, Any], read_only: bool) -> dict[str, Any]:
    """The API's view of a profile: every field, nulls included, plus read_only."""
    full = EnergyProfile.model_validate(profile).model_dump(mode="json")
    return {**full, "read_only": read_only}


def test_paper_profiles_are_seeded_and_read_only(broker_client: TestClient) -> None:
    listed = broker_client.get("/profiles").json()
    expected = [
        {**p.model_dump(mode="json"), "read_only": True}
        for p in sorted(builtin_profiles().values(), key=lambda p: p.name)
    ]
    assert listed == expected
    wheeled = broker_client.get("/profiles/wheeled").json()
    put = broker_client.put("/profiles/wheeled", json={k: v for k, v in wheeled.items() if k != "read_only"})
    assert put.status_code == 409
    assert put.json()["detail"] == "profile 'wheeled' is one of the paper's profiles and is read-only"
    assert broker_client.delete("/profiles/quadruped").status_code == 409


def test_custom_profile_lifecycle(broker_client: TestClient) -> None:
    created = broker_client.post("/profiles", json=TINY)
    assert created.status_code == 201
    assert created.headers["Location"] == "/profiles/tiny"
    assert created.json() == public(TINY, read_only=False)
    assert broker_client.post("/profiles", json=TINY).status_code == 409

    bigger = {**TINY, "battery_j": 9000.0}
    replaced = broker_client.put("/profiles/tiny", json=bigger)
    assert replaced.status_code == 200
    assert broker_client.get("/profiles/tiny").json()["battery_j"] == 9000.0
    fresh = broker_client.put("/profiles/tiny2", json={**TINY, "name": "tiny2"})
    assert fresh.status_code == 201

    mismatch = broker_client.put("/profiles/tiny", json={**TINY, "name": "other"})
    assert mismatch.status_code == 422
    assert mismatch.json()["errors"] == [
        {"pointer": "/name", "detail": "must equal the name in the URL ('tiny'), got 'other'"}
    ]

    assert broker_client.delete("/profiles/tiny").status_code == 204
    missing = broker_client.get("/profiles/tiny")
    assert missing.status_code == 404
    assert missing.json()["detail"] == "no energy profile named 'tiny'"
    assert broker_client.delete("/profiles/tiny").status_code == 404


def test_custom_profiles_are_validated(broker_client: TestClient) -> None:
    bad = {**TINY, "rx_w": -1.0, "battery_j": 0, "motion_w_at_mps": []}
    response = broker_client.post("/profiles", json=bad)
    assert response.status_code == 422
    assert response.json()["type"] == "urn:sarplan:problem:invalid-profile"
    assert response.json()["errors"] == [
        {"pointer": "/rx_w", "detail": "Input should be greater than 0"},
        {"pointer": "/motion_w_at_mps", "detail": "List should have at least 1 item after validation, not 0"},
        {"pointer": "/battery_j", "detail": "Input should be greater than 0"},
    ]
    assert broker_client.get("/profiles/tiny").status_code == 404


def test_a_profile_in_use_cannot_be_deleted(broker_client: TestClient) -> None:
    go1 = {**builtin_profiles()["quadruped"].model_dump(mode="json"), "name": "go1-copy"}
    assert broker_client.post("/profiles", json=go1).status_code == 201
    body = slow_scenario()
    body["fleet"]["profile"] = "go1-copy"
    mission_id = broker_client.post("/missions", json=body).json()["id"]
    wait_for_status(broker_client, mission_id, {"running"}, timeout_s=60)

    refused = broker_client.delete("/profiles/go1-copy")
    assert refused.status_code == 409
    assert refused.json()["detail"] == (
        "profile 'go1-copy' is used by a queued or running mission; delete it when they end"
    )

    broker_client.post(f"/missions/{mission_id}/cancel")
    assert wait_for_status(broker_client, mission_id, FINISHED, timeout_s=30)["status"] == "canceled"
    assert broker_client.delete("/profiles/go1-copy").status_code == 204


def test_a_mission_plans_with_a_stored_profile(broker_client: TestClient) -> None:
    assert broker_client.post("/profiles", json=TINY).status_code == 201
    body = small_scenario(fleet={"profile": "tiny", "available": 2})
    mission_id = broker_client.post("/missions", json=body).json()["id"]
    done = wait_for_status(broker_client, mission_id, FINISHED)
    assert done["status"] == "succeeded"
    assert done["profile"] == "tiny"
    plan = broker_client.get(f"/missions/{mission_id}/plan").json()
    assert plan["profile"] == EnergyProfile.model_validate(TINY).model_dump(mode="json")


def test_geojson_of_an_infeasible_mission_with_a_stored_profile(broker_client: TestClient) -> None:
    """Regression (issue 9): the GeoJSON of a plan with no robot used to compile the scenario
    again without the stored profiles, and answered 422 "unknown energy profile"."""
    weak = {**TINY, "name": "weak", "battery_j": 50.0}  # the fixed draw alone empties it
    assert broker_client.post("/profiles", json=weak).status_code == 201
    body = small_scenario(fleet={"profile": "weak", "available": 2})
    mission_id = broker_client.post("/missions", json=body).json()["id"]
    done = wait_for_status(broker_client, mission_id, FINISHED)
    assert done["status"] == "succeeded"
    plan = broker_client.get(f"/missions/{mission_id}/plan").json()
    assert plan["status"] == "infeasible"
    assert plan["robots"] == []
    assert plan["start"] == {"col": 0, "row": 0, "x_m": 5.0, "y_m": 5.0}
    geo = broker_client.get(f"/missions/{mission_id}/plan.geojson")
    assert geo.status_code == 200, geo.text
    starts = [f for f in geo.json()["features"] if f["properties"]["kind"] == "start"]
    assert len(starts) == 1
    assert starts[0]["geometry"]["type"] == "Point"
    assert [f["properties"]["kind"] for f in geo.json()["features"]] == ["area", "start"]
