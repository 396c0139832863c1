"""HTTP plumbing: problem documents for framework errors, health, readiness, OpenAPI."""

from __future__ import annotations

import json

from fastapi.testclient import TestClient

from app.api.examples import SCENARIO_EXAMPLES
from app.api.main import create_app
from app.config import Settings
from tests.conftest import SCENARIO_DIRS, TEST_HOSTS, TEST_ORIGIN


def test_unknown_route_and_wrong_method_are_problems(embedded_client: TestClient) -> None:
    missing = embedded_client.get("/nowhere")
    assert missing.status_code == 404
    assert missing.headers["content-type"] == "application/problem+json"
    assert missing.json() == {
        "type": "about:blank",
        "title": "Not Found",
        "status": 404,
        "detail": "no route matches /nowhere",
        "instance": "/nowhere",
    }
    wrong = embedded_client.delete("/missions")
    assert wrong.status_code == 405
    assert wrong.json()["detail"] == "DELETE is not allowed on /missions"


def test_unexpected_errors_are_500_problems_without_a_trace(embedded_settings: Settings) -> None:
    app = create_app(embedded_settings)

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError("secret internals /etc/passwd")

    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/boom")
    assert response.status_code == 500
    assert response.headers["content-type"] == "application/problem+json"
    assert response.json() == {
        "type": "about:blank",
        "title": "Internal Server Error",
        "status": 500,
        "detail": "the server failed to handle this request; the error is logged",
        "instance": "/boom",
    }


def test_health_and_readiness_in_broker_mode(broker_client: TestClient) -> None:
    assert broker_client.get("/healthz").json() == {
        "status": "ok",
        "checks": {},
        "access": "open-loopback",
        "access_detail": "open: no API key is active; reachable from this machine only (loopback)",
    }
    assert broker_client.get("/readyz").json() == {
        "status": "ok",
        "checks": {"database": "ok", "broker": "ok"},
    }


def test_not_ready_when_the_broker_is_unreachable(pg_url: str) -> None:
    settings = Settings(database_url=pg_url, broker_url="redis://127.0.0.1:1/0", allowed_hosts=TEST_HOSTS)
    with TestClient(create_app(settings)) as client:
        response = client.get("/readyz")
        assert client.get("/healthz").status_code == 200
    assert response.status_code == 503
    assert response.json()["detail"] == "not ready: broker unreachable"


def test_openapi_documents_the_scenario_and_the_paper_examples(
    embedded_client: TestClient,
) -> None:
    schema = embedded_client.get("/openapi.json").json()
    body = schema["paths"]["/missions"]["post"]["requestBody"]["content"]["application/json"]
    assert body["schema"] == {"$ref": "#/components/schemas/Scenario"}
    assert {"Scenario", "EnergyProfile", "Problem"} <= set(schema["components"]["schemas"])
    for name, example in SCENARIO_EXAMPLES.items():
        shared = next(d / f"{name}.json" for d in SCENARIO_DIRS if (d / f"{name}.json").is_file())
        expected = json.loads(shared.read_text())
        expected["area"]["origin"] = TEST_ORIGIN
        assert example["value"] == expected
        assert body["examples"][name]["value"] == expected
    assert embedded_client.get("/docs").status_code == 200
