"""A mission's figures over HTTP (PostgreSQL + Redis + Celery): the stored plan rendered as SVG
and PNG, 404 naming the figures for any other file, 409 with Retry-After while the plan is not
ready, another tenant's mission unknown."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.planner import Plan
from app.planner.output.figures import render_figure
from app.services.keys import create_key
from tests.conftest import FINISHED, slow_scenario, small_scenario, wait_for_status

UNKNOWN = "00000000-0000-4000-8000-000000000000"
PROBLEM = "application/problem+json"
FIGURES = {
    "explored.svg": "image/svg+xml",
    "explored.png": "image/png",
    "battery.svg": "image/svg+xml",
    "battery.png": "image/png",
}
NO_SUCH_FIGURE = "a mission's figures are explored.svg, explored.png, battery.svg and battery.png"


def _finished(client: TestClient) -> str:
    mission_id: str = client.post("/missions", json=small_scenario()).json()["id"]
    assert wait_for_status(client, mission_id, FINISHED)["status"] == "succeeded"
    return mission_id


def test_the_four_figures_of_a_finished_mission(broker_client: TestClient) -> None:
    mission_id = _finished(broker_client)
    plan = Plan.model_validate(broker_client.get(f"/missions/{mission_id}/plan").json())
    for filename, media_type in FIGURES.items():
        path = f"/missions/{mission_id}/figures/{filename}"
        response = broker_client.get(path)
        assert response.status_code == 200, response.text
        assert response.headers["content-type"] == media_type
        assert response.headers["cache-control"] == "private, max-age=86400, immutable"
        name, fmt = filename.split(".")
        assert response.content == render_figure(plan, name, fmt)  # the stored plan, drawn
        if fmt == "svg":
            assert ET.fromstring(response.content).tag == "{http://www.w3.org/2000/svg}svg"
        else:
            assert response.content.startswith(b"\x89PNG\r\n\x1a\n")
        etag = response.headers["etag"]
        again = broker_client.get(path, headers={"If-None-Match": etag})
        assert (again.status_code, again.content, again.headers["etag"]) == (304, b"", etag)
        head = broker_client.head(path)
        assert (head.status_code, head.content, head.headers["etag"]) == (200, b"", etag)
        # The client asked for gzip or brotli: the length is that of the bytes sent.
        assert head.headers["content-length"] == response.headers["content-length"]
    svg_only = broker_client.get(
        f"/missions/{mission_id}/figures/explored.svg", headers={"Accept": "image/png"}
    )
    assert (svg_only.status_code, svg_only.headers["content-type"]) == (406, PROBLEM)
    assert svg_only.json()["detail"] == (
        "this resource is available as image/svg+xml; Accept admits none of them"
    )


@pytest.mark.parametrize(
    "filename", ["paths.svg", "explored.pdf", "explored", "battery.SVG", "explored.svg.png"]
)
def test_any_other_figure_is_404_naming_the_figures(broker_client: TestClient, filename: str) -> None:
    mission_id = _finished(broker_client) if filename == "paths.svg" else UNKNOWN
    path = f"/missions/{mission_id}/figures/{filename}"
    response = broker_client.get(path)
    assert response.status_code == 404
    assert response.headers["content-type"] == PROBLEM
    assert response.json() == {
        "type": "urn:sarplan:problem:not-found",
        "title": "Not found",
        "status": 404,
        "detail": f"no figure '{filename}'; {NO_SUCH_FIGURE}",
        "instance": path,
    }


def test_figures_are_409_with_retry_after_until_the_plan_is_ready(broker_client: TestClient) -> None:
    mission_id = broker_client.post("/missions", json=slow_scenario()).json()["id"]
    for filename in FIGURES:
        response = broker_client.get(f"/missions/{mission_id}/figures/{filename}")
        assert response.status_code == 409
        assert response.headers["Retry-After"] == "2"
        assert response.headers["cache-control"] == "no-store"
        assert response.json()["type"] == "urn:sarplan:problem:not-ready"
    assert broker_client.post(f"/missions/{mission_id}/cancel").status_code == 202
    assert wait_for_status(broker_client, mission_id, FINISHED, timeout_s=30)["status"] == "canceled"
    after = broker_client.get(f"/missions/{mission_id}/figures/battery.png")
    assert after.status_code == 409
    assert after.json()["detail"] == f"mission {mission_id} ended canceled; it has no plan"
    assert "Retry-After" not in after.headers


def test_another_tenants_mission_and_an_unknown_one_are_404(
    broker_client: TestClient, clean_pg: Engine
) -> None:
    alpha = {"Authorization": f"Bearer {create_key(clean_pg, tenant='alpha', role='operator').key}"}
    alpha_viewer = {"Authorization": f"Bearer {create_key(clean_pg, tenant='alpha', role='viewer').key}"}
    beta = {"Authorization": f"Bearer {create_key(clean_pg, tenant='beta', role='admin').key}"}
    broker_client.headers.update(alpha)
    mission_id = _finished(broker_client)
    del broker_client.headers["Authorization"]
    for filename in FIGURES:
        path = f"/missions/{mission_id}/figures/{filename}"
        assert broker_client.get(path, headers=alpha_viewer).status_code == 200  # a viewer may read them
        assert broker_client.get(path).status_code == 401
        for headers, missing in ((beta, mission_id), (alpha, UNKNOWN)):
            response = broker_client.get(path.replace(mission_id, missing), headers=headers)
            assert response.status_code == 404
            assert response.json()["detail"] == f"no mission with id '{missing}'"
