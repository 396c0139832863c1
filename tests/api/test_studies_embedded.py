"""A study in embedded mode: SQLite file, its points planned by the service's own planning
processes (two here, so that points plan side by side), the same table as with the workers."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.api.main import create_app
from app.config import Settings
from app.db import repository as repo
from app.db.engine import make_engine, session_scope
from tests.api.test_studies import tiny_study, wait_for_study


def test_a_study_completes_in_embedded_mode(embedded_settings: Settings) -> None:
    settings = embedded_settings.model_copy(update={"embedded_workers": 2})
    with TestClient(create_app(settings)) as client:
        created = client.post("/studies", json=tiny_study())
        assert created.status_code == 202, created.text
        study_id = created.json()["id"]
        done = wait_for_study(client, study_id, {"succeeded"})
        assert [row["fleet_size"] for row in done["table"]] == [2, 2, 3, 3]
        assert [row["completion_s"] for row in done["table"]] == [20, 20, 30, 30]
        figure = client.get(f"/studies/{study_id}/figures/curves.png")
        assert figure.status_code == 200
        assert figure.content.startswith(b"\x89PNG\r\n\x1a\n")
        assert client.get("/missions").json()["items"] == []
        assert client.get("/readyz").json()["checks"]["embedded_pool"] == "ok"
    engine = make_engine(settings.database_url)
    try:
        with session_scope(engine) as session:
            runs = [repo.list_attempts(session, row["mission_id"]) for row in done["table"]]
    finally:
        engine.dispose()
    # Each point ran once, in one of the service's planning processes.
    assert [len(r) for r in runs] == [1, 1, 1, 1]
    assert all(r[0].worker.startswith("embedded@") and r[0].outcome == "succeeded" for r in runs)
