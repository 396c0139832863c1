"""The dashboard's service side: its page and files with their own Content-Security-Policy and
caching, ``GET /me`` and ``GET /missions/{id}/map`` (what the browser tests in tests/web use)."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

from app.api.main import create_app
from app.config import Settings
from app.db.engine import make_engine
from app.services.keys import create_key
from tests.conftest import FINISHED, TEST_ORIGIN, small_scenario, wait_for_status

DASHBOARD_CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; font-src 'self'; "
    "connect-src 'self'; manifest-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'"
)
API_CSP = "default-src 'none'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'"


def test_the_page_and_its_files(embedded_client: TestClient) -> None:
    page = embedded_client.get("/")
    assert page.status_code == 200
    assert page.headers["content-type"] == "text/html; charset=utf-8"
    assert page.headers["content-security-policy"] == DASHBOARD_CSP
    assert page.headers["cache-control"] == "no-cache"
    assert page.headers["x-frame-options"] == "DENY"
    assert "<script>" not in page.text  # no inline script: the policy would refuse it
    assert '<meta name="sarplan-basemap" content="" data-attribution="">' in page.text
    again = embedded_client.get("/", headers={"If-None-Match": page.headers["etag"]})
    assert (again.status_code, again.content) == (304, b"")

    (script,) = re.findall(r'<script type="module" crossorigin src="(/assets/[^"]+\.js)"', page.text)
    (style,) = re.findall(r'<link rel="stylesheet" crossorigin href="(/assets/[^"]+\.css)"', page.text)
    for path, media_type in ((script, "text/javascript; charset=utf-8"), (style, "text/css; charset=utf-8")):
        asset = embedded_client.get(path)
        assert asset.status_code == 200, path
        assert asset.headers["content-type"] == media_type
        assert asset.headers["cache-control"] == "public, max-age=31536000, immutable"
        assert asset.headers["content-security-policy"] == DASHBOARD_CSP
        assert asset.headers["x-content-type-options"] == "nosniff"
        head = embedded_client.head(path)
        assert (head.status_code, head.content, head.headers["etag"]) == (200, b"", asset.headers["etag"])
        cached = embedded_client.get(path, headers={"If-None-Match": asset.headers["etag"]})
        assert cached.status_code == 304
    for missing in ("/assets/nope.js", "/assets/..%2Fsecurity.py", "/assets/index.html", "/assets/x.exe"):
        answer = embedded_client.get(missing)
        assert answer.status_code == 404, missing
        assert answer.headers["content-type"] == "application/problem+json"
        assert answer.headers["content-security-policy"] == API_CSP
    # The API keeps its own policy; the dashboard is not an operation of the API document.
    assert embedded_client.get("/missions").headers["content-security-policy"] == API_CSP
    paths = embedded_client.get("/openapi.json").json()["paths"]
    assert "/" not in paths
    assert not any(p.startswith("/assets") for p in paths)


def test_the_basemap_setting_reaches_the_page_and_its_policy(embedded_settings: Settings) -> None:
    settings = embedded_settings.model_copy(
        update={
            "basemap_url": "https://{s}.tiles.example.org/{z}/{x}/{y}.png",
            "basemap_attribution": "© Tiles & Co",
        }
    )
    with TestClient(create_app(settings)) as client:
        page = client.get("/")
    assert (
        '<meta name="sarplan-basemap" content="https://{s}.tiles.example.org/{z}/{x}/{y}.png" '
        'data-attribution="© Tiles &amp; Co">'
    ) in page.text
    assert (
        "img-src 'self' data: blob: https://*.tiles.example.org;" in page.headers["content-security-policy"]
    )


def test_me_says_who_the_caller_is(embedded_client: TestClient, embedded_settings: Settings) -> None:
    assert embedded_client.get("/me").json() == {"tenant": "default", "role": "admin", "open_mode": True}
    engine = make_engine(embedded_settings.database_url)
    try:
        viewer = create_key(engine, tenant="rescue", role="viewer").key
    finally:
        engine.dispose()
    me = embedded_client.get("/me", headers={"Authorization": f"Bearer {viewer}"})
    assert me.json() == {"tenant": "rescue", "role": "viewer", "open_mode": False}
    assert "etag" in me.headers
    assert embedded_client.get("/me").status_code == 401
    operation = embedded_client.get("/openapi.json", headers={"Authorization": f"Bearer {viewer}"}).json()
    me_doc = operation["paths"]["/me"]["get"]
    assert me_doc["responses"]["200"]["content"]["application/json"]["schema"] == {
        "$ref": "#/components/schemas/Me"
    }
    assert me_doc["security"] == [{"bearerAuth": []}]


def _planned(client: TestClient, scenario: dict[str, object]) -> tuple[str, dict[str, object]]:
    mission_id = client.post("/missions", json=scenario).json()["id"]
    assert wait_for_status(client, mission_id, FINISHED)["status"] == "succeeded"
    return mission_id, client.get(f"/missions/{mission_id}/plan").json()


def test_the_map_of_a_plan_in_the_local_frame_and_in_lon_lat(embedded_client: TestClient) -> None:
    scenario = small_scenario(
        area={"width_m": 40, "height_m": 30, "origin": dict(TEST_ORIGIN)},
        obstacles=[{"x_m": 20, "y_m": 10, "width_m": 10, "height_m": 10}],
        target_response_time_s=60,
    )
    mission_id, plan = _planned(embedded_client, scenario)
    local = embedded_client.get(f"/missions/{mission_id}/map").json()
    assert (local["frame"], local["georeferenced"], local["cols"], local["rows"]) == ("local", True, 4, 3)
    assert local["corners"] is None
    assert local["area"] == [[[[40.0, 0.0], [40.0, 30.0], [0.0, 30.0], [0.0, 0.0], [40.0, 0.0]]]]
    assert len(local["obstacles"]) == 1
    (ring,) = local["obstacles"][0]
    assert {tuple(p) for p in ring} == {(20.0, 10.0), (30.0, 10.0), (30.0, 20.0), (20.0, 20.0)}
    first: dict[tuple[int, int], int] = {}
    for robot in plan["robots"]:  # type: ignore[attr-defined]
        for p in robot["path"]:
            first[(p["col"], p["row"])] = min(first.get((p["col"], p["row"]), p["instant"]), p["instant"])
    free = [(c, r) for r in range(3) for c in range(4) if (c, r) != (2, 1)]
    assert local["cells"] == [[c, r, first.get((c, r))] for c, r in free]
    assert local["instants"] == plan["grid"]["instants"]  # type: ignore[index]
    assert local["times_s"] == [t["time_s"] for t in plan["timeline"]]  # type: ignore[attr-defined]
    assert local["sites"] == [{"kind": "start", "name": None, "position": [5.0, 5.0]}]
    assert [r["positions"] for r in local["robots"]] == [
        [[p["x_m"], p["y_m"]] for p in robot["path"]]
        for robot in plan["robots"]  # type: ignore[attr-defined]
    ]

    lonlat = embedded_client.get(f"/missions/{mission_id}/map", params={"frame": "lonlat"}).json()
    assert lonlat["frame"] == "lonlat"
    assert len(lonlat["corners"]) == 5 * 4
    assert lonlat["corners"][0] == [TEST_ORIGIN["lon"], TEST_ORIGIN["lat"]]
    assert lonlat["cells"] == local["cells"]
    geojson = embedded_client.get(f"/missions/{mission_id}/plan.geojson").json()
    paths = [
        f["geometry"]["coordinates"] for f in geojson["features"] if f["properties"]["kind"] == "robot_path"
    ]
    assert [r["positions"] for r in lonlat["robots"]] == paths


def test_the_map_follows_the_plan_rules(embedded_client: TestClient) -> None:
    scenario = small_scenario(area={"width_m": 30, "height_m": 30})
    mission_id, _ = _planned(embedded_client, scenario)
    refused = embedded_client.get(f"/missions/{mission_id}/map", params={"frame": "lonlat"})
    assert refused.status_code == 409
    assert "georeferenced" in refused.json()["detail"]
    assert embedded_client.get(f"/missions/{mission_id}/map", params={"frame": "utm"}).status_code == 422
    assert embedded_client.get("/missions/nope/map").status_code == 404
