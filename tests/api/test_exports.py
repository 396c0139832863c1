"""GET /missions/{id}/plan.{format} on PostgreSQL + Redis + Celery: every format of a finished
mission (media type, download name, the planner's own rendering of the stored plan), the 404 of
an unknown format, the 409 of a plan not ready and of lon/lat without georeference, the viewer
role, and the OpenAPI document."""

from __future__ import annotations

import csv
import io
import xml.etree.ElementTree as ET

import gpxpy
import yaml
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.planner import EXPORT_FORMATS, Plan, parse_scenario
from app.services.keys import create_key
from tests.api.geojson_checks import check_plan_geojson
from tests.conftest import FINISHED, TEST_ORIGIN, slow_scenario, small_scenario, wait_for_status

START = "2026-05-01T08:00:00Z"
FORMATS = ", ".join(EXPORT_FORMATS)


def _finished(client: TestClient, **changes: object) -> str:
    mission_id: str = client.post("/missions", json=small_scenario(**changes)).json()["id"]
    assert wait_for_status(client, mission_id, FINISHED)["status"] == "succeeded"
    return mission_id


def test_every_format_of_a_finished_mission(broker_client: TestClient) -> None:
    body = small_scenario(start_time=START)
    mission_id = broker_client.post("/missions", json=body).json()["id"]
    assert wait_for_status(broker_client, mission_id, FINISHED)["status"] == "succeeded"
    plan = Plan.model_validate(broker_client.get(f"/missions/{mission_id}/plan").json())
    assert plan.start_time is not None and plan.robots
    scenario = parse_scenario(body)
    for name, fmt in EXPORT_FORMATS.items():
        path = f"/missions/{mission_id}/plan.{name}"
        response = broker_client.get(path)
        assert response.status_code == 200, (name, response.text)
        assert response.headers["content-type"] == fmt.media_type, name
        assert (
            response.headers["content-disposition"] == f'attachment; filename="{mission_id}.{fmt.extension}"'
        )
        assert response.text == fmt.render(plan, scenario), name
        etag = response.headers["etag"]
        again = broker_client.get(path, headers={"If-None-Match": etag})
        assert (again.status_code, again.content) == (304, b""), name
        head = broker_client.head(path)
        assert (head.status_code, head.content, head.headers["etag"]) == (200, b"", etag), name
    # Read back with the formats' own parsers.
    base = f"/missions/{mission_id}/plan"
    gpx = gpxpy.parse(broker_client.get(f"{base}.gpx").text)
    assert len(gpx.tracks) == len(plan.robots)
    assert gpx.tracks[0].segments[0].points[0].time.isoformat() == "2026-05-01T08:00:00+00:00"
    kml = ET.fromstring(broker_client.get(f"{base}.kml").text)
    assert len(kml.findall(".//{http://www.google.com/kml/ext/2.2}Track")) == len(plan.robots)
    rows = list(csv.DictReader(io.StringIO(broker_client.get(f"{base}.csv").text)))
    assert len(rows) == sum(len(r.path) for r in plan.robots)
    waypoints = yaml.safe_load(broker_client.get(f"{base}.waypoints.yaml").text)
    assert len(waypoints["robots"]) == len(plan.robots)
    mf = broker_client.get(f"{base}.mf.json").json()
    assert [f["temporalGeometry"]["type"] for f in mf["features"]] == ["MovingPoint"] * len(plan.robots)
    geojson = broker_client.get(f"{base}.geojson").json()
    check_plan_geojson(
        geojson, robots=len(plan.robots), instants=plan.grid.instants, origin=TEST_ORIGIN, timed=True
    )
    paths = [f for f in geojson["features"] if f["properties"]["kind"] == "robot_path"]
    assert paths[0]["properties"]["datetimes"][0] == START


def test_json_formats_are_also_served_as_json_and_others_only_as_themselves(
    broker_client: TestClient,
) -> None:
    mission_id = _finished(broker_client)
    base = f"/missions/{mission_id}/plan"
    for name in ("geojson", "mf.json"):
        response = broker_client.get(f"{base}.{name}", headers={"Accept": "application/json"})
        assert (response.status_code, response.headers["content-type"]) == (200, "application/json")
        assert response.json()["type"] == "FeatureCollection"
    refused = broker_client.get(f"{base}.kml", headers={"Accept": "text/csv"})
    assert refused.status_code == 406
    assert refused.json()["detail"] == (
        "this resource is available as application/vnd.google-earth.kml+xml; Accept admits none of them"
    )
    assert broker_client.get(f"{base}.csv", headers={"Accept": "text/*"}).status_code == 200


def test_an_unknown_format_is_a_404_listing_the_formats(broker_client: TestClient) -> None:
    mission_id = _finished(broker_client)
    path = f"/missions/{mission_id}/plan.shp"
    response = broker_client.get(path)
    assert response.status_code == 404
    assert response.headers["content-type"] == "application/problem+json"
    assert response.json() == {
        "type": "urn:sarplan:problem:not-found",
        "title": "Not found",
        "status": 404,
        "detail": f"no plan format 'shp'; the formats are {FORMATS}",
        "instance": path,
    }
    assert FORMATS == "geojson, mf.json, kml, gpx, csv, waypoints.yaml"
    # plan without a suffix is still the JSON plan; a known format of an unknown mission is a 404.
    assert broker_client.get(f"/missions/{mission_id}/plan").headers["content-type"] == "application/json"
    unknown = broker_client.get("/missions/00000000-0000-4000-8000-000000000000/plan.kml")
    assert unknown.status_code == 404
    assert unknown.json()["detail"] == "no mission with id '00000000-0000-4000-8000-000000000000'"


def test_exports_of_a_plan_not_ready_are_409_with_retry_after(broker_client: TestClient) -> None:
    mission_id = broker_client.post("/missions", json=slow_scenario()).json()["id"]
    for name in EXPORT_FORMATS:
        response = broker_client.get(f"/missions/{mission_id}/plan.{name}")
        assert response.status_code == 409, name
        assert response.headers["Retry-After"] == "2"
        assert response.json()["type"] == "urn:sarplan:problem:not-ready"
    assert broker_client.post(f"/missions/{mission_id}/cancel").status_code == 202
    wait_for_status(broker_client, mission_id, FINISHED, timeout_s=30)


def test_lon_lat_formats_of_a_scenario_without_origin_are_409(broker_client: TestClient) -> None:
    mission_id = _finished(broker_client, area={"width_m": 30, "height_m": 30})
    for name in ("geojson", "mf.json", "kml", "gpx"):
        response = broker_client.get(f"/missions/{mission_id}/plan.{name}")
        assert response.status_code == 409, name
        assert response.json()["type"] == "urn:sarplan:problem:georeference"
        assert "Retry-After" not in response.headers
    for name in ("csv", "waypoints.yaml"):
        assert broker_client.get(f"/missions/{mission_id}/plan.{name}").status_code == 200, name
    rows = list(csv.DictReader(io.StringIO(broker_client.get(f"/missions/{mission_id}/plan.csv").text)))
    assert {(r["lon"], r["lat"], r["time"]) for r in rows} == {("", "", "")}


def test_a_viewer_key_may_export(broker_client: TestClient, clean_pg: Engine) -> None:
    mission_id = _finished(broker_client)  # open mode: tenant "default"
    viewer = {"Authorization": f"Bearer {create_key(clean_pg, tenant='default', role='viewer').key}"}
    assert broker_client.get(f"/missions/{mission_id}/plan.gpx", headers=viewer).status_code == 200
    assert broker_client.get(f"/missions/{mission_id}/plan.shp", headers=viewer).status_code == 404
    assert broker_client.get(f"/missions/{mission_id}/plan.gpx").status_code == 401
    assert broker_client.get(f"/missions/{mission_id}/plan.shp").status_code == 401


def test_openapi_documents_each_format(broker_client: TestClient) -> None:
    schema = broker_client.get("/openapi.json").json()
    links = schema["paths"]["/missions"]["post"]["responses"]["202"]["links"]
    for name, fmt in EXPORT_FORMATS.items():
        operation = schema["paths"][f"/missions/{{mission_id}}/plan.{name}"]["get"]
        ok = operation["responses"]["200"]
        types = {"application/json", fmt.media_type} if fmt.is_json else {fmt.media_type_name}
        assert set(ok["content"]) == types, name
        assert set(ok["headers"]) == {"Content-Disposition", "ETag"}, name
        assert operation["responses"]["409"]["headers"]["Retry-After"]["required"] is False
        assert {"304", "401", "403", "404", "406", "409"} <= set(operation["responses"])
        assert any(link["operationId"] == operation["operationId"] for link in links.values()), name
        if fmt.is_json:  # GeoJSON and MF-JSON: a FeatureCollection either way
            for content in ok["content"].values():
                assert content["schema"]["properties"]["type"] == {"const": "FeatureCollection"}, name
    assert not any("{fmt}" in path for path in schema["paths"])  # the 404 route is not documented


def test_a_replans_exports_are_dated_from_the_parents_deployment(broker_client: TestClient) -> None:
    """The replan mission plans from its parent's stored scenario, start_time included: its
    instants, at 20 s, 30 s, ... since deployment, are 08:00:20Z, 08:00:30Z, ..."""
    parent_id = _finished(
        broker_client,
        area={"width_m": 60, "height_m": 10, "origin": dict(TEST_ORIGIN)},
        exploration_rate=1.0,
        target_response_time_s=60,
        fleet={"profile": "wheeled", "available": 3},
        start_time=START,
    )
    parent = broker_client.get(f"/missions/{parent_id}/plan").json()
    robot = parent["robots"][0]
    at = robot["path"][2]
    report = {
        "elapsed_s": 20,
        "robots": [
            {
                "robot_id": robot["robot_id"],
                "status": "active",
                "x_m": at["x_m"],
                "y_m": at["y_m"],
                "battery_j": robot["battery_j"][2],
            }
        ],
    }
    child_id = broker_client.post(f"/missions/{parent_id}/replans", json=report).json()["id"]
    assert wait_for_status(broker_client, child_id, FINISHED)["status"] == "succeeded"
    rows = list(csv.DictReader(io.StringIO(broker_client.get(f"/missions/{child_id}/plan.csv").text)))
    assert [(r["time_s"], r["time"]) for r in rows[:2]] == [
        ("20.0", "2026-05-01T08:00:20Z"),
        ("30.0", "2026-05-01T08:00:30Z"),
    ]
    gpx = gpxpy.parse(broker_client.get(f"/missions/{child_id}/plan.gpx").text)
    assert gpx.tracks[0].segments[0].points[0].time.isoformat() == "2026-05-01T08:00:20+00:00"
