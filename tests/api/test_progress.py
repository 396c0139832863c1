"""Anytime progress (issue 9): while a mission's search runs, its status shows the best plan
found so far: fleet size, the smallest size not yet ruled out, completion and its bound."""

from __future__ import annotations

from fastapi.testclient import TestClient

from tests.conftest import FINISHED, quadruped_block, wait_for_status


def test_running_mission_shows_its_best_plan_so_far(broker_client: TestClient) -> None:
    created = broker_client.post("/missions", json=quadruped_block())
    assert created.status_code == 202, created.text
    mission_id = created.json()["id"]
    assert created.json()["progress"]["best"] is None
    running = wait_for_status(
        broker_client, mission_id, {"running"}, until=lambda body: body["progress"]["best"] is not None
    )
    best = running["progress"]["best"]
    assert best["fleet_size_lower_bound"] == 19
    assert best["fleet_size"] >= 19
    assert best["completion_lower_bound_epochs"] <= best["completion_epochs"] <= 179
    assert best["completion_s"] == best["completion_epochs"] * 10.0
    done = wait_for_status(broker_client, mission_id, FINISHED, timeout_s=300)
    assert done["status"] == "succeeded", done
    # The answer is at least as good as any plan shown on the way, and it is no longer shown.
    assert done["result"]["fleet_size"] <= best["fleet_size"]
    assert done["progress"]["best"] is None
