"""RFC 7946 checks on a plan's GeoJSON (lon/lat order, closed rings, one LineString per robot)."""

from __future__ import annotations

from typing import Any


def _position_ok(position: list[float], origin: dict[str, float]) -> None:
    lon, lat = position[0], position[1]
    assert -180 <= lon <= 180 and -90 <= lat <= 90
    # lon/lat order: near the origin's lon (11.34) and lat (44.49), never swapped.
    assert abs(lon - origin["lon"]) < 0.1, position
    assert abs(lat - origin["lat"]) < 0.1, position


def check_plan_geojson(
    doc: dict[str, Any], *, robots: int, instants: int, origin: dict[str, float], timed: bool = False
) -> None:
    """``timed``: the scenario has a start_time, so each path carries RFC 3339 ``datetimes``
    (MF-JSON's trajectory form) besides ``times_s``."""
    assert doc["type"] == "FeatureCollection"
    features = doc["features"]
    for feature in features:
        assert feature["type"] == "Feature"
        geometry = feature["geometry"]
        if geometry["type"] == "Polygon":
            for ring in geometry["coordinates"]:
                assert len(ring) >= 4
                assert ring[0] == ring[-1], "ring not closed"
                for position in ring:
                    _position_ok(position, origin)
        elif geometry["type"] in ("LineString", "Point"):
            positions = (
                geometry["coordinates"] if geometry["type"] == "LineString" else [geometry["coordinates"]]
            )
            for position in positions:
                _position_ok(position, origin)
    lines = [f for f in features if f["geometry"]["type"] == "LineString"]
    assert len(lines) == robots
    for line in lines:
        assert len(line["geometry"]["coordinates"]) == instants
        assert len(line["properties"]["times_s"]) == instants
        if timed:
            assert len(line["properties"]["datetimes"]) == instants
            assert all(isinstance(t, str) and t.endswith("Z") for t in line["properties"]["datetimes"])
        else:
            assert "datetimes" not in line["properties"]
