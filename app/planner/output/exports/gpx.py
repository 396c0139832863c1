"""The plan as GPX 1.1: one ``<trk>`` per robot, one ``<trkseg>`` with a ``<trkpt>`` (lat, lon)
per instant and its ``<time>`` (UTC) when the scenario has a ``start_time`` (GPX times are dates,
and optional: without a start_time there are none).

Lon/lat are those of the GeoJSON output (7 decimals), in GPX's range [-180, 180) for longitude.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from app.planner.output.exports.kml import decimal
from app.planner.output.geojson import georeferenced, position, profile_name
from app.planner.types.paths import RobotPlan
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario
from app.planner.types.timebase import iso8601

GPX_NS = "http://www.topografix.com/GPX/1/1"
XSI_NS = "http://www.w3.org/2001/XMLSchema-instance"


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    """A child element of GPX's namespace, the root's default (declared as in :mod:`.kml`)."""
    element = ET.SubElement(parent, tag, attrib)
    if text is not None:
        element.text = text
    return element


def render(plan: Plan, scenario: Scenario) -> str:
    """The GPX document (GeoreferenceError without lon/lat)."""
    _, _, frame = georeferenced(scenario, "GPX")
    root = ET.Element(
        "gpx",
        {
            "xmlns": GPX_NS,
            "xmlns:xsi": XSI_NS,
            "version": "1.1",
            "creator": "sarplan",
            "xsi:schemaLocation": f"{GPX_NS} {GPX_NS}/gpx.xsd",
        },
    )
    metadata = _sub(root, "metadata")
    _sub(metadata, "name", plan.scenario_name)
    deployment = f"deployment at {iso8601(plan.start_time)}" if plan.start_time else "no start_time"
    _sub(metadata, "desc", f"{plan.message} ({deployment})")
    for robot in plan.robots:
        _track(root, plan, robot, [position(frame, p.x_m, p.y_m) for p in robot.path])
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _track(root: ET.Element, plan: Plan, robot: RobotPlan, lonlats: list[list[float]]) -> None:
    trk = _sub(root, "trk")
    _sub(trk, "name", f"robot {robot.robot_id}")
    where = f", from {robot.launch_point}" if robot.launch_point else ""
    _sub(trk, "desc", f"{robot.cells_explored} cells explored first, {robot.energy_used_j:g} J used{where}")
    _sub(trk, "number", str(robot.robot_id))
    _sub(trk, "type", robot.profile or profile_name(plan))
    segment = _sub(trk, "trkseg")
    for point, (lon, lat) in zip(robot.path, lonlats, strict=True):
        # GPX's longitudeType is [-180, 180): the antimeridian is written as -180.
        trkpt = _sub(segment, "trkpt", lat=decimal(lat), lon=decimal(lon - 360.0 if lon >= 180.0 else lon))
        if point.time is not None:
            _sub(trkpt, "time", point.time)
