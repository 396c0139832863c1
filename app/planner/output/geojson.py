"""Render a plan as RFC 7946 GeoJSON (WGS84 lon/lat, at most 7 decimals, closed rings).

Planning happens in the local metric frame; this module holds the conversion to lon/lat that every
georeferenced output uses (GeoJSON here, MF-JSON, KML and GPX in :mod:`app.planner.output.exports`).
Every longitude written is in [-180, 180]. An area or obstacle that crosses the antimeridian is
cut there into a MultiPolygon whose parts do not cross it (RFC 7946 sec. 3.1.9); a robot's path
keeps one position per instant (its ``times_s``, ``datetimes`` and ``instants`` follow them), so it
is not cut, only its longitudes are brought into range.

Each robot's path is a Feature in the trajectory form of OGC Moving Features JSON (OGC 19-045r3,
sec. 7.1): a LineString with, in its properties, ``datetimes`` (RFC 3339 in UTC, one per position)
when the scenario has a ``start_time``, and always ``times_s`` (seconds since deployment).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from app.planner.compile.geo import LocalFrame
from app.planner.compile.grid import build_grid, local_geometry, start_cell
from app.planner.types.errors import GeoreferenceError
from app.planner.types.limits import PlannerLimits
from app.planner.types.paths import RobotPlan
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario
from app.planner.types.timebase import iso8601

_DECIMALS = 7


def normal_lon(lon: float) -> float:
    """``lon`` in [-180, 180] (180 stays 180)."""
    wrapped = (lon + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 and lon > 0 else wrapped


def position(frame: LocalFrame, x: float, y: float) -> list[float]:
    """[lon, lat] of the local point (x, y), lon in [-180, 180], both to 7 decimals."""
    lon, lat = frame.to_lonlat(x, y)
    return [round(normal_lon(lon), _DECIMALS), round(lat, _DECIMALS)]


def georeferenced(scenario: Scenario, what: str) -> tuple[BaseGeometry, list[BaseGeometry], LocalFrame]:
    """The area, the obstacles (local frame) and the frame that links it to WGS84; a scenario
    without one cannot be rendered as ``what`` (GeoreferenceError)."""
    area, obstacles, frame = local_geometry(scenario)
    if frame is None:
        raise GeoreferenceError(
            f"{what} needs a georeferenced scenario: give area.origin (lon/lat of the south-west "
            "corner) or a polygon area"
        )
    return area, obstacles, frame


def _ring(coords: Any) -> list[list[float]]:
    ring = [[round(normal_lon(lon), _DECIMALS), round(lat, _DECIMALS)] for lon, lat in coords]
    if ring[0] != ring[-1]:
        ring.append(ring[0])
    return ring


def _to_lonlat(frame: LocalFrame, geom: Polygon) -> Polygon:
    """The polygon in lon/lat, its longitudes continuous around the frame's centre (so beyond
    180 or below -180 where it crosses the antimeridian)."""
    centre = normal_lon(frame.lon0)

    def convert(xy: Any) -> Any:
        lonlat = frame.to_lonlat_array(xy)
        lonlat[:, 0] = centre + (lonlat[:, 0] - centre + 180.0) % 360.0 - 180.0
        return lonlat

    return shapely.transform(geom, convert)


_SIDES = [
    (box(-540.0, -90.0, -180.0, 90.0), 360.0),
    (box(-180.0, -90.0, 180.0, 90.0), 0.0),
    (box(180.0, -90.0, 540.0, 90.0), -360.0),
]


def _cut_at_antimeridian(poly: Polygon) -> list[Polygon]:
    """RFC 7946 sec. 3.1.9: the parts of ``poly`` on each side of the antimeridian, each shifted
    into [-180, 180]."""
    minx, _, maxx, _ = poly.bounds
    if minx >= -180.0 and maxx <= 180.0:
        return [poly]
    parts: list[Polygon] = []
    for side, shift in _SIDES:
        piece = poly.intersection(side)
        moved = shapely.transform(piece, lambda xy, dx=shift: xy + np.array([dx, 0.0]))
        parts.extend(p for p in _polygons(moved) if not p.is_empty)
    return parts


def _polygons(geom: BaseGeometry) -> list[Polygon]:
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return []


def polygon_geometry(frame: LocalFrame, geom: BaseGeometry) -> dict[str, Any]:
    """A local (multi)polygon as a GeoJSON Polygon or MultiPolygon, cut at the antimeridian."""
    # RFC 7946 3.1.6: exterior rings counterclockwise, holes clockwise.
    lonlat = [part for p in _polygons(geom) for part in _cut_at_antimeridian(_to_lonlat(frame, p))]
    polys = [orient(p, sign=1.0) for p in lonlat]
    rings = [[_ring(p.exterior.coords), *(_ring(h.coords) for h in p.interiors)] for p in polys]
    if len(rings) == 1:
        return {"type": "Polygon", "coordinates": rings[0]}
    return {"type": "MultiPolygon", "coordinates": rings}


def start_m(plan: Plan, scenario: Scenario) -> tuple[float, float]:
    """The start cell's centre, from the plan. Plans stored before they carried their start:
    a robot's first position, or (no robot) the start cell of the scenario's grid, which needs
    neither the energy profile nor anything else of the mission's compilation."""
    if plan.start is not None:
        return plan.start.x_m, plan.start.y_m
    if plan.robots:
        first = plan.robots[0].path[0]
        return first.x_m, first.y_m
    grid = build_grid(scenario, PlannerLimits())
    return grid.centre_m(start_cell(grid, scenario))


def plan_to_geojson(plan: Plan, scenario: Scenario) -> dict[str, Any]:
    """The plan as a FeatureCollection: area, obstacles, start, one LineString per robot.

    Everything comes from the plan and the scenario's geometry: nothing is planned or compiled
    again (a stored custom profile the plan used is not needed)."""
    area, obstacles, frame = georeferenced(scenario, "GeoJSON")
    features = site_features(plan, scenario, frame, area, obstacles)
    features += [_path_feature(plan, frame, robot) for robot in plan.robots]
    return {"type": "FeatureCollection", "features": features, "mission": mission_summary(plan)}


def site_features(
    plan: Plan, scenario: Scenario, frame: LocalFrame, area: BaseGeometry, obstacles: list[BaseGeometry]
) -> list[dict[str, Any]]:
    """The area, each obstacle, and the start or each launch point, as GeoJSON Features (their
    ``kind`` property says which)."""
    features: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": polygon_geometry(frame, area),
            "properties": {"kind": "area", "name": scenario.name},
        }
    ]
    for i, obstacle in enumerate(obstacles):
        features.append(
            {
                "type": "Feature",
                "geometry": polygon_geometry(frame, obstacle),
                "properties": {"kind": "obstacle", "index": i},
            }
        )
    if plan.launch_points is None:
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": position(frame, *start_m(plan, scenario))},
                "properties": {"kind": "start"},
            }
        )
    for point in plan.launch_points or []:
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": position(frame, point.x_m, point.y_m)},
                "properties": {
                    "kind": "launch_point",
                    "name": point.name,
                    "max_robots": point.max_robots,
                    "robots": point.robots,
                },
            }
        )
    return features


def _path_feature(plan: Plan, frame: LocalFrame, robot: RobotPlan) -> dict[str, Any]:
    properties: dict[str, Any] = {
        "kind": "robot_path",
        "robot_id": robot.robot_id,
        "profile": robot.profile or profile_name(plan),
        "launch_point": robot.launch_point,
        "times_s": [p.time_s for p in robot.path],
    }
    if plan.start_time is not None:
        properties["datetimes"] = [p.time for p in robot.path]
    properties.update(
        instants=[p.instant for p in robot.path],
        battery_j=robot.battery_j,
        energy_used_j=robot.energy_used_j,
        cells_explored=robot.cells_explored,
    )
    return {
        "type": "Feature",
        "id": robot.robot_id,
        "geometry": path_line(frame, robot),
        "properties": properties,
    }


def mission_summary(plan: Plan) -> dict[str, Any]:
    """What the plan answers, in a few numbers (the ``mission`` member of GeoJSON and MF-JSON)."""
    return {
        "scenario_name": plan.scenario_name,
        "status": plan.status,
        "feasible": plan.feasible,
        "fleet_size": plan.fleet_size,
        "fleet_size_proven_minimal": plan.fleet_size_proven_minimal,
        "optimal": plan.optimal,
        "profile": profile_name(plan),
        "composition": [c.model_dump() for c in plan.composition] if plan.composition else None,
        "total_cost": plan.total_cost,
        "completion_epochs": plan.completion_epochs,
        "completion_s": plan.completion_s,
        "explored_fraction": plan.explored_fraction,
        "exploration_rate": plan.exploration_rate,
        "target_response_time_s": plan.target_response_time_s,
        "energy_horizon": plan.energy_horizon,
        "start_time": iso8601(plan.start_time) if plan.start_time is not None else None,
        "epoch_s": plan.grid.epoch_s,
        "instants": plan.grid.instants,
        "message": plan.message,
    }


def path_line(frame: LocalFrame, robot: RobotPlan) -> dict[str, Any]:
    """The robot's path as a LineString, one position per instant (a robot that is planned for a
    single instant has it twice: a LineString needs two positions)."""
    coords = [position(frame, p.x_m, p.y_m) for p in robot.path]
    if len(coords) == 1:
        coords = coords * 2
    return {"type": "LineString", "coordinates": coords}


def profile_name(plan: Plan) -> str:
    """The fleet's profile, or the entries' profiles of a mixed fleet joined by ", "."""
    if plan.profile is not None:
        return plan.profile.name
    return ", ".join(p.name for p in plan.profiles)
