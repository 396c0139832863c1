"""Exports: the plan in other formats, each a pure function of the plan and its scenario's
geometry (one module per format), and the registry the API and the command line serve them from.

Lon/lat are converted only through the scenario's local frame (:mod:`app.planner.compile.geo`),
with the GeoJSON output's helpers: formats that need lon/lat raise GeoreferenceError for a
scenario that is not georeferenced; ``csv`` and ``waypoints.yaml`` work for any scenario. A plan
without robots exports as a valid empty document.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

from app.planner.output.exports import gpx, kml, mfjson, table, waypoints
from app.planner.output.geojson import plan_to_geojson
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario

GEOJSON_MEDIA_TYPE = "application/geo+json"


@dataclass(frozen=True)
class ExportFormat:
    name: str
    """What follows ``plan.`` in the URL, and the ``--format`` of ``sarplan export``."""
    title: str
    render: Callable[[Plan, Scenario], str]
    media_type: str
    extension: str
    """Of the file name (``<mission id>.<extension>``)."""
    summary: str

    @property
    def media_type_name(self) -> str:
        """The media type without its parameters (``text/csv``)."""
        return self.media_type.split(";", 1)[0].strip()

    @property
    def is_json(self) -> bool:
        """A JSON format (also served as application/json when a client asks for it)."""
        return self.media_type_name.endswith("+json")


def _geojson(plan: Plan, scenario: Scenario) -> str:
    # The bytes FastAPI's JSONResponse wrote for this document before the exports existed.
    return json.dumps(
        plan_to_geojson(plan, scenario), ensure_ascii=False, allow_nan=False, separators=(",", ":")
    )


FORMATS: dict[str, ExportFormat] = {
    f.name: f
    for f in (
        ExportFormat(
            "geojson",
            "GeoJSON",
            _geojson,
            GEOJSON_MEDIA_TYPE,
            "geojson",
            "RFC 7946 GeoJSON: area, obstacles, start, one LineString per robot (MF-JSON trajectories)",
        ),
        # MF-JSON extends GeoJSON with foreign members, and its features keep "geometry" and
        # "properties": it is GeoJSON, and the standard (OGC 19-045r3, clause 8) lists
        # application/geo+json among its media types.
        ExportFormat(
            "mf.json",
            "MF-JSON",
            mfjson.render,
            GEOJSON_MEDIA_TYPE,
            "mf.json",
            "OGC Moving Features JSON: one MovingPoint per robot, with its battery over time",
        ),
        ExportFormat(
            "kml",
            "KML",
            kml.render,
            kml.KML_MEDIA_TYPE,
            "kml",
            "KML 2.2: area and obstacles as polygons, one gx:Track per robot",
        ),
        ExportFormat("gpx", "GPX", gpx.render, "application/gpx+xml", "gpx", "GPX 1.1: one track per robot"),
        ExportFormat(
            "csv",
            "CSV",
            table.render,
            "text/csv; charset=utf-8",
            "csv",
            "CSV: one row per robot and instant (cell, local x/y, lon/lat, battery, cells explored)",
        ),
        ExportFormat(
            "waypoints.yaml",
            "Waypoints",
            waypoints.render,
            "application/yaml",
            "waypoints.yaml",
            "YAML: each robot's poses in the local frame, for a ROS 2 Nav2 waypoint follower",
        ),
    )
}
