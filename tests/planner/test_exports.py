"""The plan's exports, each read back with a real parser (json, xml.etree, gpxpy, csv, yaml) and
checked against the plan: every lon/lat is the local frame's conversion of the path's x_m/y_m,
every time is start_time + time_s, every battery the plan's."""

from __future__ import annotations

import copy
import csv
import io
import itertools
import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import gpxpy
import pytest
import yaml

from app.planner import (
    EXPORT_FORMATS,
    GeoreferenceError,
    Plan,
    Scenario,
    parse_replan,
    parse_scenario,
    plan_mission,
    replan_mission,
)
from app.planner.compile.geo import LocalFrame
from app.planner.compile.grid import local_geometry
from app.planner.output.exports.table import COLUMNS
from tests.planner.conftest import load_example
from tests.planner.invariants import check_plan

KML = "{http://www.opengis.net/kml/2.2}"
GX = "{http://www.google.com/kml/ext/2.2}"
GPX = "{http://www.topografix.com/GPX/1/1}"
RFC3339_Z = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z")
UNIX_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
START = "2026-05-01T10:00:00+02:00"
START_UTC = datetime(2026, 5, 1, 8, tzinfo=UTC)
LONLAT_TOLERANCE = 1e-7


@dataclass(frozen=True)
class Case:
    plan: Plan
    scenario: Scenario

    @property
    def frame(self) -> LocalFrame | None:
        return local_geometry(self.scenario)[2]

    def render(self, fmt: str) -> str:
        return EXPORT_FORMATS[fmt].render(self.plan, self.scenario)


def _case(data: dict[str, Any]) -> Case:
    scenario = parse_scenario(data)
    return Case(plan_mission(scenario), scenario)


def _small(**changes: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "small",
        "area": {"width_m": 30, "height_m": 30, "origin": {"lon": 11.3426, "lat": 44.4949}},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "exploration_rate": 0.5,
        "target_response_time_s": 40,
        "fleet": {"profile": "wheeled", "available": 2},
    }
    data.update(changes)
    return {k: v for k, v in data.items() if v is not None}


TINY_BATTERY = {
    "name": "tiny",
    "rx_w": 1.0,
    "tx_w": 1.0,
    "sensing_w": 3.0,
    "idle_w": 1.0,
    "motion_w_at_mps": [[1.0, 2.0]],
    "battery_j": 10.0,
    "max_speed_mps": 2.0,
}


def _mixed() -> dict[str, Any]:
    """A 6 x 1 corridor, 3 instants, launch points at both ends, one wheeled robot and one
    quadruped: the answer sends one of each, one from each end."""
    return _small(
        area={"width_m": 60, "height_m": 10, "origin": {"lon": 11.3426, "lat": 44.4949}},
        exploration_rate=1.0,
        target_response_time_s=30,
        start=None,
        launch_points=[{"name": "west", "x_m": 5, "y_m": 5}, {"name": "east", "x_m": 55, "y_m": 5}],
        fleet={
            "mix": [
                {"profile": "wheeled", "available": 1},
                {"profile": "quadruped", "available": 1, "cost": 3},
            ]
        },
        start_time="2026-05-01T08:00:00Z",
    )


@pytest.fixture(scope="module")
def cases() -> dict[str, Case]:
    rectangle = load_example("georeferenced-obstacles")
    rectangle["start_time"] = START
    local = _small(area={"width_m": 30, "height_m": 30}, start_time=START)
    built = {
        "rectangle": _case(rectangle),  # area.origin, obstacles, a start_time with an offset
        "polygon": _case(load_example("polygon-area")),  # a polygon area with a hole, no start_time
        "local": _case(local),  # not georeferenced
        "mixed": _case(_mixed()),  # launch points, two kinds of robot
        "no robots": _case(_small(fleet={"profile": TINY_BATTERY, "available": 2}, start_time=START)),
    }
    assert built["no robots"].plan.status == "infeasible" and built["no robots"].plan.robots == []
    assert {r.profile for r in built["mixed"].plan.robots} == {"wheeled", "quadruped"}
    assert all(built[name].plan.robots for name in ("rectangle", "polygon", "local", "mixed"))
    return built


GEOREFERENCED = ["rectangle", "polygon", "mixed", "no robots"]
TIMED = {"rectangle", "local", "mixed", "no robots"}


def _lonlat(case: Case, x_m: float, y_m: float) -> tuple[float, float]:
    assert case.frame is not None
    return case.frame.to_lonlat(x_m, y_m)


def _assert_lonlat(case: Case, point: Any, lon: float, lat: float) -> None:
    want_lon, want_lat = _lonlat(case, point.x_m, point.y_m)
    assert abs(lon - want_lon) <= LONLAT_TOLERANCE and abs(lat - want_lat) <= LONLAT_TOLERANCE


def _start(case: Case) -> datetime | None:
    return case.scenario.start_time


def _moment(case: Case, time_s: float) -> datetime:
    """The date an export gives an instant: start_time + time_s, or from the Unix epoch."""
    return (_start(case) or UNIX_EPOCH) + timedelta(seconds=time_s)


def _date(text: str) -> datetime:
    assert RFC3339_Z.fullmatch(text), text
    return datetime.fromisoformat(text)


# --- the plans' dates ----------------------------------------------------------------------------


def test_the_plans_pass_the_invariants_and_a_wrong_date_fails_them(cases: dict[str, Case]) -> None:
    for name, case in cases.items():
        if name != "polygon":  # the invariants' oracle grids rectangle areas only
            check_plan(case.plan, case.scenario)
    case = cases["rectangle"]
    robot = case.plan.robots[0]
    late = robot.path[1].model_copy(update={"time": "2026-05-01T08:00:11Z"})  # time_s is 10
    corrupt = robot.model_copy(update={"path": [robot.path[0], late, *robot.path[2:]]})
    plan = case.plan.model_copy(update={"robots": [corrupt, *case.plan.robots[1:]]})
    with pytest.raises(
        AssertionError, match=r"robot 1 instant 2: time 2026-05-01T08:00:11Z != 2026-05-01T08:00:10"
    ):
        check_plan(plan, case.scenario)
    undated = _case(_small())
    check_plan(undated.plan, undated.scenario)
    first = undated.plan.timeline[0].model_copy(update={"time": "2026-05-01T08:00:00Z"})
    dated = undated.plan.model_copy(update={"timeline": [first, *undated.plan.timeline[1:]]})
    with pytest.raises(
        AssertionError, match="timeline instant 1: time 2026-05-01T08:00:00Z without a start_time"
    ):
        check_plan(dated, undated.scenario)


# --- the registry --------------------------------------------------------------------------------


def test_the_registry_names_each_format_its_media_type_and_extension() -> None:
    assert {name: (f.media_type, f.extension) for name, f in EXPORT_FORMATS.items()} == {
        "geojson": ("application/geo+json", "geojson"),
        "mf.json": ("application/geo+json", "mf.json"),
        "kml": ("application/vnd.google-earth.kml+xml", "kml"),
        "gpx": ("application/gpx+xml", "gpx"),
        "csv": ("text/csv; charset=utf-8", "csv"),
        "waypoints.yaml": ("application/yaml", "waypoints.yaml"),
    }


@pytest.mark.parametrize("fmt", ["geojson", "mf.json", "kml", "gpx"])
def test_formats_in_lon_lat_need_a_georeferenced_scenario(cases: dict[str, Case], fmt: str) -> None:
    with pytest.raises(GeoreferenceError, match=r"needs a georeferenced scenario: give area\.origin"):
        cases["local"].render(fmt)


# --- GeoJSON (the times; the rest is in test_geojson.py) --------------------------------------------


@pytest.mark.parametrize("name", GEOREFERENCED)
def test_geojson_paths_carry_times_s_and_with_a_start_time_datetimes(
    cases: dict[str, Case], name: str
) -> None:
    case = cases[name]
    doc = json.loads(case.render("geojson"))
    paths = [f for f in doc["features"] if f["properties"]["kind"] == "robot_path"]
    assert len(paths) == len(case.plan.robots)
    for feature, robot in zip(paths, case.plan.robots, strict=True):
        props = feature["properties"]
        assert props["times_s"] == [p.time_s for p in robot.path]
        assert props["battery_j"] == robot.battery_j
        for point, (lon, lat) in zip(robot.path, feature["geometry"]["coordinates"], strict=False):
            _assert_lonlat(case, point, lon, lat)
        if name in TIMED:
            assert [_date(t) for t in props["datetimes"]] == [_moment(case, t) for t in props["times_s"]]
        else:
            assert "datetimes" not in props


# --- MF-JSON -------------------------------------------------------------------------------------


def _check_parametric_values(values: dict[str, Any], instants: int) -> None:
    """OGC 19-045r3 req. 2.23-2.27: a ParametricValues object."""
    assert len(values["datetimes"]) == instants
    properties = {k: v for k, v in values.items() if k != "datetimes"}
    assert properties
    for prop in properties.values():
        assert prop["type"] in ("Measure", "Text", "Image")
        assert len(prop["values"]) == instants
        assert prop.get("interpolation", "Discrete") in ("Discrete", "Step", "Linear", "Regression")
        if "form" in prop:
            assert len(prop["form"]) == 3 or prop["form"].startswith("http")


@pytest.mark.parametrize("name", GEOREFERENCED)
def test_mf_json_is_a_moving_feature_collection_of_moving_points(cases: dict[str, Case], name: str) -> None:
    case = cases[name]
    doc = json.loads(case.render("mf.json"))
    # Req. 2.38: a FeatureCollection of MovingFeatures; the default CRSs stated (sec. 7.2.3.3).
    assert doc["type"] == "FeatureCollection"
    assert doc["crs"] == {"type": "Name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}
    assert doc["trs"] == {"type": "Name", "properties": {"name": "urn:ogc:data:time:iso8601"}}
    assert doc["label"] == case.plan.scenario_name
    assert len(doc["features"]) == len(case.plan.robots)
    for feature, robot in zip(doc["features"], case.plan.robots, strict=True):
        assert feature["type"] == "Feature"
        assert feature["id"] == robot.robot_id
        geometry = feature["temporalGeometry"]
        # Req. 2.6-2.8 and 2.12: a MovingPoint, one position per instant, a known motion curve.
        assert geometry["type"] == "MovingPoint"
        assert geometry["interpolation"] in ("Discrete", "Step", "Linear", "Quadratic", "Cubic")
        assert len(geometry["datetimes"]) == len(geometry["coordinates"]) == len(robot.path)
        moments = [_date(t) for t in geometry["datetimes"]]
        assert moments == [_moment(case, p.time_s) for p in robot.path]
        assert all(a < b for a, b in itertools.pairwise(moments))
        for point, (lon, lat) in zip(robot.path, geometry["coordinates"], strict=True):
            _assert_lonlat(case, point, lon, lat)
        # Req. 2.22: an array of ParametricValues; the battery is the plan's.
        assert isinstance(feature["temporalProperties"], list)
        for values in feature["temporalProperties"]:
            _check_parametric_values(values, len(robot.path))
        battery = feature["temporalProperties"][0]["battery_j"]
        assert battery["values"] == robot.battery_j and battery["form"] == "JOU"
        assert feature["temporalProperties"][0]["datetimes"] == geometry["datetimes"]
        assert feature["time"] == [geometry["datetimes"][0], geometry["datetimes"][-1]]
        # Still GeoJSON: a geometry and properties.
        assert feature["geometry"]["type"] == "LineString"
        assert feature["properties"]["profile"] == robot.profile
    if case.plan.robots:
        assert doc["time"] == doc["features"][0]["time"]
    else:
        assert "time" not in doc
    assert doc["mission"]["fleet_size"] == case.plan.fleet_size


def test_mf_json_without_a_start_time_counts_from_the_unix_epoch_and_says_so(cases: dict[str, Case]) -> None:
    doc = json.loads(cases["polygon"].render("mf.json"))
    assert doc["mission"]["start_time"] is None
    assert "no start_time" in doc["mission"]["time_origin"]
    assert doc["features"][0]["temporalGeometry"]["datetimes"][0] == "1970-01-01T00:00:00Z"


# --- KML -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", GEOREFERENCED)
def test_kml_has_a_track_per_robot_with_a_when_per_coord(cases: dict[str, Case], name: str) -> None:
    case = cases[name]
    root = ET.fromstring(case.render("kml"))
    assert root.tag == f"{KML}kml"
    document = root.find(f"{KML}Document")
    assert document is not None
    placemarks = document.findall(f"{KML}Placemark")
    names = [p.findtext(f"{KML}name") for p in placemarks]
    assert sum(1 for n in names if n and n.startswith("area")) == 1
    assert sum(1 for n in names if n and n.startswith("obstacle")) == len(case.scenario.obstacles)
    area = placemarks[names.index(next(n for n in names if n and n.startswith("area")))]
    assert area.findall(f".//{KML}Polygon/{KML}outerBoundaryIs/{KML}LinearRing/{KML}coordinates")
    if case.scenario.launch_points is not None:
        assert sum(1 for n in names if n and n.startswith("launch point")) == len(case.scenario.launch_points)
    tracks = root.findall(f".//{GX}Track")
    assert len(tracks) == len(case.plan.robots)
    for track, robot in zip(tracks, case.plan.robots, strict=True):
        whens = [w.text or "" for w in track.findall(f"{KML}when")]
        coords = [c.text or "" for c in track.findall(f"{GX}coord")]
        assert len(whens) == len(coords) == len(robot.path)
        assert [_date(w) for w in whens] == [_moment(case, p.time_s) for p in robot.path]
        for point, text in zip(robot.path, coords, strict=True):
            lon, lat, altitude = (float(v) for v in text.split())
            _assert_lonlat(case, point, lon, lat)
            assert altitude == 0
        battery = track.findall(f"{KML}ExtendedData/{KML}SchemaData/{GX}SimpleArrayData/{GX}value")
        assert [float(v.text or "") for v in battery] == robot.battery_j


def test_kml_polygon_area_keeps_its_hole(cases: dict[str, Case]) -> None:
    root = ET.fromstring(cases["polygon"].render("kml"))
    area = next(
        p for p in root.iter(f"{KML}Placemark") if (p.findtext(f"{KML}name") or "").startswith("area")
    )
    polygon = area.find(f"{KML}Polygon")
    assert polygon is not None
    assert len(polygon.findall(f"{KML}outerBoundaryIs")) == 1
    assert len(polygon.findall(f"{KML}innerBoundaryIs")) == 1  # the pond
    description = root.findtext(f"{KML}Document/{KML}description") or ""
    assert "no start_time" in description and "1970-01-01T00:00:00Z" in description


# --- GPX -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", GEOREFERENCED)
def test_gpx_has_a_track_per_robot_with_a_point_per_instant(cases: dict[str, Case], name: str) -> None:
    case = cases[name]
    text = case.render("gpx")
    assert ET.fromstring(text).tag == f"{GPX}gpx"
    gpx = gpxpy.parse(text)
    assert gpx.version == "1.1"
    assert len(gpx.tracks) == len(case.plan.robots)
    for track, robot in zip(gpx.tracks, case.plan.robots, strict=True):
        assert track.name == f"robot {robot.robot_id}" and track.type == robot.profile
        assert len(track.segments) == 1
        points = track.segments[0].points
        assert len(points) == len(robot.path)
        for point, trkpt in zip(robot.path, points, strict=True):
            _assert_lonlat(case, point, trkpt.longitude, trkpt.latitude)
            if name in TIMED:
                assert trkpt.time == _moment(case, point.time_s)
            else:
                assert trkpt.time is None


# --- CSV -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["rectangle", "polygon", "local", "mixed", "no robots"])
def test_csv_has_a_row_per_robot_and_instant(cases: dict[str, Case], name: str) -> None:
    case = cases[name]
    reader = csv.DictReader(io.StringIO(case.render("csv")))
    rows = list(reader)
    assert tuple(reader.fieldnames or ()) == COLUMNS
    assert len(rows) == sum(len(r.path) for r in case.plan.robots)
    expected = [(robot, i) for robot in case.plan.robots for i in range(len(robot.path))]
    for row, (robot, i) in zip(rows, expected, strict=True):
        point = robot.path[i]
        assert (int(row["robot"]), int(row["instant"])) == (robot.robot_id, point.instant)
        assert float(row["time_s"]) == point.time_s
        assert (int(row["col"]), int(row["row"])) == (point.col, point.row)
        assert (float(row["x_m"]), float(row["y_m"])) == (point.x_m, point.y_m)
        assert float(row["battery_j"]) == robot.battery_j[i]
        if case.frame is None:
            assert row["lon"] == row["lat"] == ""
        else:
            _assert_lonlat(case, point, float(row["lon"]), float(row["lat"]))
        if name in TIMED:
            assert _date(row["time"]) == _moment(case, point.time_s)
        else:
            assert row["time"] == ""


@pytest.mark.parametrize("name", ["rectangle", "polygon", "local", "mixed"])
def test_csv_explored_cells_count_up_to_the_replays_cells_explored(cases: dict[str, Case], name: str) -> None:
    """From the plan's paths alone, explored_cells ends at each robot's cells_explored (which the
    planner's energy replay counts): it rises by one when the robot enters a cell no robot was
    in before, and starts at 0."""
    case = cases[name]
    rows = list(csv.DictReader(io.StringIO(case.render("csv"))))
    for robot in case.plan.robots:
        counts = [int(r["explored_cells"]) for r in rows if int(r["robot"]) == robot.robot_id]
        assert counts[0] == 0 and counts[-1] == robot.cells_explored
        assert all(b - a in (0, 1) for a, b in itertools.pairwise(counts))


def test_csv_of_a_plan_without_robots_is_its_header() -> None:
    case = _case(_small(fleet={"profile": TINY_BATTERY, "available": 2}))
    assert case.render("csv") == ",".join(COLUMNS) + "\r\n"


# --- Nav2 waypoints ------------------------------------------------------------------------------


def _yaw(orientation: dict[str, float]) -> float:
    assert orientation["x"] == orientation["y"] == 0.0
    assert math.isclose(orientation["z"] ** 2 + orientation["w"] ** 2, 1.0, rel_tol=1e-12)
    return 2 * math.atan2(orientation["z"], orientation["w"])


def _same_angle(a: float, b: float) -> bool:
    return math.isclose(math.cos(a - b), 1.0, abs_tol=1e-12)


@pytest.mark.parametrize("name", ["rectangle", "polygon", "local", "mixed", "no robots"])
def test_waypoints_are_poses_in_the_local_frame_facing_the_next_waypoint(
    cases: dict[str, Case], name: str
) -> None:
    case = cases[name]
    text = case.render("waypoints.yaml")
    assert "origin at the area's south-west corner" in text
    doc = yaml.safe_load(text)
    assert doc["frame_id"] == "map"
    if case.frame is None:
        assert doc["origin"] is None
    else:
        lon, lat = case.frame.to_lonlat(0.0, 0.0)
        assert doc["origin"] == {"lon": lon, "lat": lat}
    assert len(doc["robots"]) == len(case.plan.robots)
    for entry, robot in zip(doc["robots"], case.plan.robots, strict=True):
        assert entry["robot_id"] == robot.robot_id and entry["profile"] == robot.profile
        assert entry["times_s"] == [p.time_s for p in robot.path]
        if name in TIMED:
            assert [_date(t) for t in entry["times"]] == [_moment(case, p.time_s) for p in robot.path]
        poses = entry["poses"]
        assert len(poses) == len(robot.path)
        for pose, point in zip(poses, robot.path, strict=True):
            assert pose["header"]["frame_id"] == "map"
            assert pose["pose"]["position"] == {"x": point.x_m, "y": point.y_m, "z": 0.0}
        yaws = [_yaw(p["pose"]["orientation"]) for p in poses]
        points = [(p.x_m, p.y_m) for p in robot.path]
        for i in range(len(points) - 1):
            ahead = next((q for q in points[i + 1 :] if q != points[i]), None)
            if ahead is not None:  # faces the next waypoint it moves to
                heading = math.atan2(ahead[1] - points[i][1], ahead[0] - points[i][0])
                assert _same_angle(yaws[i], heading), (robot.robot_id, i)


def test_waypoints_after_the_last_move_keep_its_heading() -> None:
    """A 3 x 1 corridor, 4 instants: the robot moves east twice then waits (one robot is
    enough, so the plan is known): the last pose faces east, like the move that reached it."""
    case = _case(
        _small(
            area={"width_m": 30, "height_m": 10},
            exploration_rate=1.0,
            fleet={"profile": "wheeled", "available": 1},
        )
    )
    (robot,) = case.plan.robots
    assert [(p.col, p.row) for p in robot.path] == [(0, 0), (1, 0), (2, 0), (2, 0)]
    poses = yaml.safe_load(case.render("waypoints.yaml"))["robots"][0]["poses"]
    assert [_yaw(p["pose"]["orientation"]) for p in poses] == [0.0, 0.0, 0.0, 0.0]


# --- empty plans, replans ------------------------------------------------------------------------


def test_a_plan_without_robots_exports_valid_empty_documents(cases: dict[str, Case]) -> None:
    case = cases["no robots"]
    geojson = json.loads(case.render("geojson"))
    assert [f["properties"]["kind"] for f in geojson["features"]] == ["area", "start"]
    assert json.loads(case.render("mf.json"))["features"] == []
    kml = ET.fromstring(case.render("kml"))
    assert kml.findall(f".//{GX}Track") == [] and kml.find(f"{KML}Document") is not None
    assert gpxpy.parse(case.render("gpx")).tracks == []
    assert yaml.safe_load(case.render("waypoints.yaml"))["robots"] == []


def test_a_replans_times_count_from_the_parents_deployment() -> None:
    """A 6 x 1 corridor planned from 08:00:00Z; the robot continues from where the plan has it at
    20 s: the replan's instants are at 20 s, 30 s, ... since deployment, so 08:00:20Z on."""
    corridor = _small(
        area={"width_m": 60, "height_m": 10, "origin": {"lon": 11.3426, "lat": 44.4949}},
        exploration_rate=1.0,
        target_response_time_s=60,
        fleet={"profile": "wheeled", "available": 3},
        start_time="2026-05-01T08:00:00Z",
    )
    scenario = parse_scenario(corridor)
    parent = plan_mission(scenario)
    robot = parent.robots[0]
    at_20 = robot.path[2]
    state = {
        "elapsed_s": 20,
        "robots": [
            {
                "robot_id": robot.robot_id,
                "status": "active",
                "x_m": at_20.x_m,
                "y_m": at_20.y_m,
                "battery_j": robot.battery_j[2],
            }
        ],
    }
    # The replan compiles the parent's scenario itself: the plan it gives keeps its start_time.
    child_scenario = parse_scenario(copy.deepcopy(parent.scenario))
    replan = replan_mission(child_scenario, parent, parse_replan(state))
    assert replan.start_time == parent.start_time == datetime(2026, 5, 1, 8, tzinfo=UTC)
    path = replan.robots[0].path
    assert (path[0].time_s, path[0].time) == (20.0, "2026-05-01T08:00:20Z")
    assert [p.time for p in path] == [p.time for p in robot.path[2:]]
    assert replan.timeline[0].time == "2026-05-01T08:00:20Z"
    case = Case(replan, child_scenario)
    rows = list(csv.DictReader(io.StringIO(case.render("csv"))))
    assert [_date(r["time"]) for r in rows] == [
        START_UTC + timedelta(seconds=20 + 10 * i) for i in range(len(path))
    ]
