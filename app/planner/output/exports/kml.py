"""The plan as KML 2.2 with Google's gx extension: a Document whose Placemarks are the area, the
obstacles (Polygons, a MultiGeometry where the antimeridian cuts one), the start or launch points,
and one ``gx:Track`` per robot.

A track has a ``<when>`` and a ``<gx:coord>`` (lon lat altitude 0) per instant, and the battery at
each instant as a ``gx:SimpleArrayData`` of the Document's Schema. The ``<when>`` are the plan's
absolute times with a ``start_time``, else counted from 1970-01-01T00:00:00Z (:mod:`.clock`; the
Document's description says which). Lon/lat are those of the GeoJSON output (7 decimals).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

from app.planner.output.exports.clock import dates, time_origin
from app.planner.output.geojson import georeferenced, position, profile_name, site_features
from app.planner.types.paths import RobotPlan
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario

KML_NS = "http://www.opengis.net/kml/2.2"
GX_NS = "http://www.google.com/kml/ext/2.2"
KML_MEDIA_TYPE = "application/vnd.google-earth.kml+xml"
_TRACK_SCHEMA = "robot-track"


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    """A child element named as written: KML's namespace is the root's default, gx's is ``gx:``
    (both declared on the root; ElementTree's own prefixes live in one process-wide table, and
    its default namespace refuses the unqualified attributes KML uses)."""
    element = ET.SubElement(parent, tag, attrib)
    if text is not None:
        element.text = text
    return element


def decimal(value: float) -> str:
    """A lon/lat in fixed notation (XML Schema decimals take no exponent)."""
    return f"{value:.7f}"


def render(plan: Plan, scenario: Scenario) -> str:
    """The KML document (GeoreferenceError without lon/lat)."""
    area, obstacles, frame = georeferenced(scenario, "KML")
    root = ET.Element("kml", {"xmlns": KML_NS, "xmlns:gx": GX_NS})
    document = _sub(root, "Document")
    _sub(document, "name", plan.scenario_name)
    _sub(document, "description", f"{plan.message} Times: {time_origin(plan)}.")
    schema = _sub(document, "Schema", id=_TRACK_SCHEMA, name=_TRACK_SCHEMA)
    field = _sub(schema, "gx:SimpleArrayField", name="battery_j", type="float")
    _sub(field, "displayName", "battery [J]")
    for feature in site_features(plan, scenario, frame, area, obstacles):
        _site_placemark(document, feature)
    for robot in plan.robots:
        _track_placemark(document, plan, robot, [position(frame, p.x_m, p.y_m) for p in robot.path])
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _site_placemark(document: ET.Element, feature: dict[str, Any]) -> None:
    props = feature["properties"]
    kind = props["kind"]
    names = {
        "area": f"area {props.get('name', '')}".strip(),
        "obstacle": f"obstacle {props.get('index')}",
        "start": "start",
        "launch_point": f"launch point {props.get('name')}",
    }
    placemark = _sub(document, "Placemark")
    _sub(placemark, "name", names[kind])
    geometry = feature["geometry"]
    if geometry["type"] == "Point":
        point = _sub(placemark, "Point")
        _sub(point, "coordinates", ",".join(decimal(v) for v in geometry["coordinates"]))
        return
    polygons = [geometry["coordinates"]] if geometry["type"] == "Polygon" else geometry["coordinates"]
    parent = placemark if len(polygons) == 1 else _sub(placemark, "MultiGeometry")
    for rings in polygons:
        polygon = _sub(parent, "Polygon")
        for i, ring in enumerate(rings):
            boundary = _sub(polygon, "outerBoundaryIs" if i == 0 else "innerBoundaryIs")
            linear_ring = _sub(boundary, "LinearRing")
            _sub(
                linear_ring,
                "coordinates",
                " ".join(f"{decimal(lon)},{decimal(lat)}" for lon, lat in ring),
            )


def _track_placemark(document: ET.Element, plan: Plan, robot: RobotPlan, lonlats: list[list[float]]) -> None:
    placemark = _sub(document, "Placemark", id=f"robot-{robot.robot_id}")
    _sub(placemark, "name", f"robot {robot.robot_id}")
    where = f", from {robot.launch_point}" if robot.launch_point else ""
    _sub(
        placemark,
        "description",
        f"{robot.profile or profile_name(plan)}{where}: {robot.cells_explored} cells explored first, "
        f"{robot.energy_used_j:g} J used",
    )
    track = _sub(placemark, "gx:Track")
    for when in dates(robot.path):
        _sub(track, "when", when)
    for lon, lat in lonlats:
        _sub(track, "gx:coord", f"{decimal(lon)} {decimal(lat)} 0")
    data = _sub(_sub(track, "ExtendedData"), "SchemaData", schemaUrl=f"#{_TRACK_SCHEMA}")
    battery = _sub(data, "gx:SimpleArrayData", name="battery_j")
    for value in robot.battery_j:
        _sub(battery, "gx:value", repr(value))
