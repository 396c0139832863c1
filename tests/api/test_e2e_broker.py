"""End to end on PostgreSQL + Redis + a real Celery worker: the paper's 50x50 m scenarios."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from tests.api.geojson_checks import check_plan_geojson
from tests.conftest import FINISHED, TEST_ORIGIN, load_scenario, wait_for_status


@pytest.mark.parametrize("name", ["paper-50x50-wheeled", "paper-50x50-quadruped"])
def test_paper_scenario_plans_three_robots(broker_client: TestClient, name: str) -> None:
    response = broker_client.post("/missions", json=load_scenario(name))
    assert response.status_code == 202, response.text
    mission = response.json()
    assert mission["status"] == "queued"
    assert response.headers["Location"] == f"/missions/{mission['id']}"
    assert response.headers["Retry-After"] == "2"

    done = wait_for_status(broker_client, mission["id"], FINISHED)
    assert done["status"] == "succeeded", done
    assert done["attempt"] == 1
    assert done["error"] is None
    assert done["started_at"] is not None and done["finished_at"] is not None
    assert done["result"]["fleet_size"] == 3
    assert done["result"]["feasible"] is True
    outcomes = [(t["fleet_size"], t["outcome"]) for t in done["progress"]["trials"]]
    assert outcomes[-1] == (3, "optimal")
    assert [size for size, _ in outcomes] == [1, 2, 3]
    assert "Retry-After" not in broker_client.get(f"/missions/{mission['id']}").headers

    plan = broker_client.get(f"/missions/{mission['id']}/plan")
    assert plan.status_code == 200
    assert plan.json()["fleet_size"] == 3
    assert len(plan.json()["robots"]) == 3
    instants = plan.json()["grid"]["instants"]

    geo = broker_client.get(f"/missions/{mission['id']}/plan.geojson")
    assert geo.status_code == 200
    assert geo.headers["content-type"] == "application/geo+json"
    check_plan_geojson(geo.json(), robots=3, instants=instants, origin=TEST_ORIGIN)
