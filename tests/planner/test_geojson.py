"""The plan as RFC 7946 GeoJSON."""

from __future__ import annotations

import itertools
import json
import re
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from pyproj import Geod
from shapely.geometry import LinearRing

from app.planner import GeoreferenceError, parse_scenario, plan_mission, plan_to_geojson
from tests.planner.conftest import load_example

GEOD = Geod(ellps="WGS84")


def _decimals(value: float) -> int:
    text = repr(value)
    return len(text.split(".")[1]) if "." in text else 0


@pytest.fixture(scope="module")
def rendered() -> tuple[dict[str, Any], dict[str, Any]]:
    data = load_example("georeferenced-obstacles")
    scenario = parse_scenario(data)
    plan = plan_mission(scenario)
    return data, json.loads(json.dumps(plan_to_geojson(plan, scenario)))


def test_feature_collection_shape(rendered: tuple[dict[str, Any], dict[str, Any]]) -> None:
    data, doc = rendered
    assert doc["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("area") == 1
    assert kinds.count("obstacle") == len(data["obstacles"])
    assert kinds.count("start") == 1
    assert kinds.count("robot_path") == doc["mission"]["fleet_size"] == 2
    assert doc["mission"]["status"] == "optimal"


def test_positions_are_lon_lat_with_at_most_7_decimals(
    rendered: tuple[dict[str, Any], dict[str, Any]],
) -> None:
    _, doc = rendered
    for feature in doc["features"]:
        geom = feature["geometry"]
        coords = geom["coordinates"]
        flat = (
            [coords]
            if geom["type"] == "Point"
            else coords
            if geom["type"] == "LineString"
            else [p for ring in coords for p in ring]
        )
        for lon, lat in flat:
            assert 2.17 < lon < 2.18 and 41.38 < lat < 41.39
            assert _decimals(lon) <= 7 and _decimals(lat) <= 7


def test_rings_closed_and_exterior_counterclockwise(
    rendered: tuple[dict[str, Any], dict[str, Any]],
) -> None:
    _, doc = rendered
    for feature in doc["features"]:
        if feature["geometry"]["type"] != "Polygon":
            continue
        exterior = feature["geometry"]["coordinates"][0]
        assert exterior[0] == exterior[-1]
        assert LinearRing(exterior).is_ccw


def test_area_corners_are_georeferenced(rendered: tuple[dict[str, Any], dict[str, Any]]) -> None:
    data, doc = rendered
    area = next(f for f in doc["features"] if f["properties"]["kind"] == "area")
    ring = area["geometry"]["coordinates"][0]
    origin = data["area"]["origin"]
    assert [origin["lon"], origin["lat"]] in ring
    # The rectangle's sides measure 60 m and 40 m on the ellipsoid (to a centimetre).
    lons = sorted({p[0] for p in ring})
    lats = sorted({p[1] for p in ring})
    _, _, width = GEOD.inv(lons[0], lats[0], lons[-1], lats[0])
    _, _, height = GEOD.inv(lons[0], lats[0], lons[0], lats[-1])
    assert width == pytest.approx(60.0, abs=0.05)
    assert height == pytest.approx(40.0, abs=0.05)


def test_one_linestring_per_robot_with_times_and_battery(
    rendered: tuple[dict[str, Any], dict[str, Any]],
) -> None:
    _, doc = rendered
    instants = doc["mission"]["instants"]
    paths = [f for f in doc["features"] if f["properties"]["kind"] == "robot_path"]
    assert sorted(f["properties"]["robot_id"] for f in paths) == [1, 2]
    for feature in paths:
        props = feature["properties"]
        assert feature["id"] == props["robot_id"]
        assert feature["geometry"]["type"] == "LineString"
        assert len(feature["geometry"]["coordinates"]) == instants == 10
        assert props["times_s"] == [10.0 * i for i in range(instants)]
        assert "datetimes" not in props  # no start_time: no absolute times
        assert len(props["battery_j"]) == instants
        assert props["battery_j"][0] == 72000.0
        assert props["profile"] == "wheeled"
    assert doc["mission"]["start_time"] is None


def test_with_a_start_time_each_path_is_an_mf_json_trajectory() -> None:
    """OGC 19-045r3 sec. 7.1 (MF-JSON Trajectory): a LineString Feature whose properties hold
    ``datetimes``, RFC 3339 strings with Z, strictly increasing, one per position."""
    data = load_example("georeferenced-obstacles")
    data["start_time"] = "2026-05-01T10:00:00+02:00"
    scenario = parse_scenario(data)
    plan = plan_mission(scenario)
    doc = json.loads(json.dumps(plan_to_geojson(plan, scenario)))
    start = datetime(2026, 5, 1, 8, tzinfo=UTC)
    assert doc["mission"]["start_time"] == "2026-05-01T10:00:00+02:00"
    paths = [f for f in doc["features"] if f["properties"]["kind"] == "robot_path"]
    assert len(paths) == len(plan.robots) == 2
    for feature, robot in zip(paths, plan.robots, strict=True):
        props = feature["properties"]
        stamps = props["datetimes"]
        assert len(stamps) == len(feature["geometry"]["coordinates"]) == len(robot.path)
        assert all(re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z", t) for t in stamps)
        moments = [datetime.fromisoformat(t) for t in stamps]
        assert moments == [start + timedelta(seconds=t) for t in props["times_s"]]
        assert all(a < b for a, b in itertools.pairwise(moments))
        # Every other array of the properties is a temporal attribute of the same length.
        arrays = {k: v for k, v in props.items() if isinstance(v, list)}
        assert {len(v) for v in arrays.values()} == {len(stamps)}


def test_geojson_needs_georeference() -> None:
    scenario = parse_scenario(load_example("paper-50x50-wheeled"))
    plan = plan_mission(scenario)
    with pytest.raises(GeoreferenceError, match=r"area\.origin"):
        plan_to_geojson(plan, scenario)


def test_polygon_area_with_hole() -> None:
    data = load_example("polygon-area")
    scenario = parse_scenario(data)
    plan = plan_mission(scenario)
    doc = plan_to_geojson(plan, scenario)
    area = next(f for f in doc["features"] if f["properties"]["kind"] == "area")
    rings = area["geometry"]["coordinates"]
    assert len(rings) == 2  # exterior and the pond
    assert LinearRing(rings[0]).is_ccw and not LinearRing(rings[1]).is_ccw
    start = next(f for f in doc["features"] if f["properties"]["kind"] == "start")
    lon, lat = start["geometry"]["coordinates"]
    # The start cell's centre is within one cell diagonal of the requested lon/lat start.
    _, _, dist = GEOD.inv(lon, lat, data["start"]["lon"], data["start"]["lat"])
    assert dist < data["cell_size_m"] * 2**0.5
