"""The instants' times as dates, for the formats whose every instant must have one (MF-JSON's
``datetimes``, KML's ``<when>``).

With the scenario's ``start_time`` they are the plan's own absolute times. Without one, deployment
is taken at the Unix epoch, 1970-01-01T00:00:00Z, so that the dates still read as the time since
deployment (the file says so); formats where a time may be left out (GeoJSON, GPX, CSV) leave it
out instead.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime

from app.planner.types.paths import PathPoint
from app.planner.types.plan import Plan
from app.planner.types.timebase import clock_time, iso8601

UNIX_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def dates(points: Sequence[PathPoint]) -> list[str]:
    """Each point's time, RFC 3339 in UTC."""
    return [p.time if p.time is not None else clock_time(UNIX_EPOCH, p.time_s) for p in points]


def time_origin(plan: Plan) -> str:
    """The time the dates count from, in words."""
    if plan.start_time is not None:
        return f"deployment at {iso8601(plan.start_time)} (the scenario's start_time)"
    return (
        "the scenario has no start_time: times count from deployment taken at "
        "1970-01-01T00:00:00Z (the Unix epoch)"
    )
