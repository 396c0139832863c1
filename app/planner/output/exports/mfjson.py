"""The plan as OGC Moving Features JSON, its Prism encoding (OGC 19-045r3, sec. 7.2): a
MovingFeatureCollection with one MovingFeature per robot.

Each robot's ``temporalGeometry`` is a MovingPoint: its positions (``coordinates``, lon/lat as in
GeoJSON) at the plan's instants (``datetimes``), moving linearly between them (``interpolation``
"Linear": a robot crosses one cell per epoch). Its ``temporalProperties`` hold the battery at the
same instants (a Measure in joules, UN/CEFACT Rec. 20 code ``JOU``, linear between instants since
each epoch draws its energy at constant power). Each feature keeps GeoJSON's ``geometry`` (the
path as a LineString) and ``properties``, so the document is GeoJSON too, with foreign members.
The default CRSs are stated: WGS84 lon/lat and ISO 8601 times. The dates are the plan's absolute
times with a ``start_time``, else counted from 1970-01-01T00:00:00Z (:mod:`.clock`).

A plan without robots gives a collection with no features (the standard asks for at least one;
an empty collection is what GeoJSON readers take for "nothing planned").
"""

from __future__ import annotations

import json
from typing import Any

from app.planner.compile.geo import LocalFrame
from app.planner.output.exports.clock import dates, time_origin
from app.planner.output.geojson import georeferenced, mission_summary, path_line, position, profile_name
from app.planner.types.paths import RobotPlan
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario

CRS84 = {"type": "Name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}
ISO8601 = {"type": "Name", "properties": {"name": "urn:ogc:data:time:iso8601"}}


def plan_to_mfjson(plan: Plan, scenario: Scenario) -> dict[str, Any]:
    """The MovingFeatureCollection of the plan's robots (GeoreferenceError without lon/lat)."""
    _, _, frame = georeferenced(scenario, "MF-JSON")
    features = [_moving_feature(plan, frame, robot) for robot in plan.robots]
    collection: dict[str, Any] = {
        "type": "FeatureCollection",
        "label": plan.scenario_name,
        "crs": CRS84,
        "trs": ISO8601,
    }
    if features:
        collection["time"] = features[0]["time"]  # every robot is planned over the same instants
    collection["features"] = features
    collection["mission"] = {**mission_summary(plan), "time_origin": time_origin(plan)}
    return collection


def _moving_feature(plan: Plan, frame: LocalFrame, robot: RobotPlan) -> dict[str, Any]:
    datetimes = dates(robot.path)
    return {
        "type": "Feature",
        "id": robot.robot_id,
        "temporalGeometry": {
            "type": "MovingPoint",
            "datetimes": datetimes,
            "coordinates": [position(frame, p.x_m, p.y_m) for p in robot.path],
            "interpolation": "Linear",
        },
        "temporalProperties": [
            {
                "datetimes": datetimes,
                "battery_j": {
                    "type": "Measure",
                    "form": "JOU",
                    "values": robot.battery_j,
                    "interpolation": "Linear",
                    "description": "Battery charge [J] (eq. 8)",
                },
            }
        ],
        "time": [datetimes[0], datetimes[-1]],
        "geometry": path_line(frame, robot),
        "properties": {
            "robot_id": robot.robot_id,
            "profile": robot.profile or profile_name(plan),
            "launch_point": robot.launch_point,
            "energy_used_j": robot.energy_used_j,
            "cells_explored": robot.cells_explored,
        },
    }


def render(plan: Plan, scenario: Scenario) -> str:
    return json.dumps(
        plan_to_mfjson(plan, scenario), ensure_ascii=False, allow_nan=False, separators=(",", ":")
    )
