"""End to end in embedded mode: SQLite file, the same runner in the API's own thread pool."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.api.main import create_app
from app.config import Settings
from app.db.engine import make_engine
from app.db.models import DEFAULT_TENANT
from app.services.missions import accept_mission
from tests.api.geojson_checks import check_plan_geojson
from tests.conftest import FINISHED, TEST_ORIGIN, load_scenario, small_scenario, wait_for_status


def test_paper_scenario_in_embedded_mode(embedded_client: TestClient) -> None:
    response = embedded_client.post("/missions", json=load_scenario("paper-50x50-wheeled"))
    assert response.status_code == 202, response.text
    mission_id = response.json()["id"]

    done = wait_for_status(embedded_client, mission_id, FINISHED)
    assert done["status"] == "succeeded", done
    assert done["result"]["fleet_size"] == 3

    plan = embedded_client.get(f"/missions/{mission_id}/plan").json()
    assert len(plan["robots"]) == 3
    geo = embedded_client.get(f"/missions/{mission_id}/plan.geojson")
    assert geo.headers["content-type"] == "application/geo+json"
    check_plan_geojson(geo.json(), robots=3, instants=plan["grid"]["instants"], origin=TEST_ORIGIN)
    ready = embedded_client.get("/readyz").json()
    assert ready == {"status": "ok", "checks": {"database": "ok", "embedded_pool": "ok"}}


class _Dropped:
    """A dispatcher whose process 'crashed' before running anything."""

    def send(self, mission_id: str) -> None:
        pass

    def ping(self) -> None:
        pass


def test_missions_queued_before_a_restart_are_planned(embedded_settings: Settings) -> None:
    engine = make_engine(embedded_settings.database_url)
    accepted = accept_mission(
        engine, _Dropped(), embedded_settings, DEFAULT_TENANT, small_scenario(), idempotency_key=None
    )
    engine.dispose()
    mission_id = accepted.record.mission.id

    with TestClient(create_app(embedded_settings)) as client:
        done = wait_for_status(client, mission_id, FINISHED, timeout_s=60)
    assert done["status"] == "succeeded", done
    assert done["attempt"] == 1
