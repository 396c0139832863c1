"""The as-run trails of an execution: each robot's reported positions in time order, as RFC
7946 GeoJSON (one LineString Feature per robot, in the trajectory form the plan's GeoJSON uses:
``times_s`` since t0 and ``datetimes`` in UTC beside the positions) and as CSV (one row per report).
GeoJSON needs a georeferenced area; CSV gives the local frame, and lon/lat where there is one."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from datetime import datetime, timedelta
from typing import Any

from app.planner.compile.geo import LocalFrame
from app.planner.execution.ingest import TrackedReport
from app.planner.output.geojson import normal_lon
from app.planner.types.errors import GeoreferenceError
from app.planner.types.timebase import iso8601

_DECIMALS = 7
CSV_COLUMNS = (
    "robot_id", "seq", "t_s", "time", "x_m", "y_m", "lon", "lat", "col", "row",
    "on_obstacle", "battery_j", "state", "errors",
)  # fmt: skip


def _by_robot(reports: Sequence[TrackedReport]) -> dict[int, list[TrackedReport]]:
    out: dict[int, list[TrackedReport]] = {}
    for r in sorted(reports, key=lambda r: (r.robot_id, r.t_s, r.seq)):
        out.setdefault(r.robot_id, []).append(r)
    return out


def trails_geojson(
    reports: Sequence[TrackedReport], frame: LocalFrame | None, t0: datetime
) -> dict[str, Any]:
    """A FeatureCollection of each robot's trail (a Point for a robot with one report)."""
    if frame is None:
        raise GeoreferenceError("the area is not georeferenced: the trails have no lon/lat (use trails.csv)")
    features = []
    for robot_id, trail in _by_robot(reports).items():
        positions = []
        for r in trail:
            lon, lat = frame.to_lonlat(r.x_m, r.y_m)
            positions.append([round(normal_lon(lon), _DECIMALS), round(lat, _DECIMALS)])
        geometry: dict[str, Any] = (
            {"type": "Point", "coordinates": positions[0]}
            if len(positions) == 1
            else {"type": "LineString", "coordinates": positions}
        )
        features.append(
            {
                "type": "Feature",
                "id": f"robot-{robot_id}",
                "geometry": geometry,
                "properties": {
                    "kind": "trail",
                    "robot_id": robot_id,
                    "times_s": [r.t_s for r in trail],
                    "datetimes": [iso8601(t0 + timedelta(seconds=r.t_s)) for r in trail],
                    "battery_j": [r.battery_j for r in trail],
                    "states": [r.state for r in trail],
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def trails_csv(reports: Sequence[TrackedReport], frame: LocalFrame | None, t0: datetime) -> str:
    """One row per report, by robot then time (CSV_COLUMNS)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for trail in _by_robot(reports).values():
        for r in trail:
            lon: object = ""
            lat: object = ""
            if frame is not None:
                lo, la = frame.to_lonlat(r.x_m, r.y_m)
                lon, lat = round(normal_lon(lo), _DECIMALS), round(la, _DECIMALS)
            errors = ";".join(f"{e.get('level')}:{e.get('type') or ''}" for e in r.errors)
            writer.writerow(
                [r.robot_id, r.seq, r.t_s, iso8601(t0 + timedelta(seconds=r.t_s)), r.x_m, r.y_m, lon, lat,
                 r.cell[0], r.cell[1], str(r.on_obstacle).lower(), r.battery_j, r.state, errors]
            )  # fmt: skip
    return out.getvalue()
