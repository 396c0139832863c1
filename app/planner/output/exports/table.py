"""The plan as CSV (RFC 4180): one row per robot and instant, in robot then instant order.

Columns: ``robot`` (id), ``instant`` (1-based), ``time_s`` (seconds since deployment), ``time``
(start_time + time_s, RFC 3339 in UTC; empty without a start_time), ``col``, ``row`` (the cell),
``x_m``, ``y_m`` (its centre in the local frame), ``lon``, ``lat`` (WGS84, as in the GeoJSON
output; empty when the scenario is not georeferenced), ``battery_j`` and ``explored_cells``.

``explored_cells`` counts, from the plan's paths alone, the cells the robot has explored first up
to and including the instant: the cells it is in at an instant after the first while no robot of
the plan was in them at any earlier instant. Cells the robots start in are explored at the first
instant by no one in particular, and two robots that enter the same unexplored cell at the same
instant both count it (both pay its sensing, eq. 8): at the last instant it is the robot's
``cells_explored``. A replan's plan does not list the cells explored before it, so there a robot
counts the cells it is the first of the replan to enter (``cells_explored`` leaves out those that
were explored before the replan).
"""

from __future__ import annotations

import csv
import io

from app.planner.compile.grid import local_geometry
from app.planner.output.geojson import position
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario

COLUMNS = (
    "robot",
    "instant",
    "time_s",
    "time",
    "col",
    "row",
    "x_m",
    "y_m",
    "lon",
    "lat",
    "battery_j",
    "explored_cells",
)


def explored_first(plan: Plan) -> list[list[int]]:
    """``[r][t]``: cells robot ``plan.robots[r]`` has explored first by 0-based instant t (see the
    module docstring)."""
    if not plan.robots:
        return []
    instants = len(plan.robots[0].path)
    seen = {(r.path[0].col, r.path[0].row) for r in plan.robots}
    counts = [[0] for _ in plan.robots]
    for t in range(1, instants):
        cells = [(r.path[t].col, r.path[t].row) for r in plan.robots]
        for series, cell in zip(counts, cells, strict=True):
            series.append(series[-1] + (cell not in seen))
        seen.update(cells)
    return counts


def render(plan: Plan, scenario: Scenario) -> str:
    """The CSV text, header first (only the header when the plan has no robots)."""
    _, _, frame = local_geometry(scenario)
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(COLUMNS)
    for robot, explored in zip(plan.robots, explored_first(plan), strict=True):
        for point, battery, cells in zip(robot.path, robot.battery_j, explored, strict=True):
            lonlat = position(frame, point.x_m, point.y_m) if frame is not None else ["", ""]
            writer.writerow(
                [
                    robot.robot_id,
                    point.instant,
                    point.time_s,
                    point.time or "",
                    point.col,
                    point.row,
                    point.x_m,
                    point.y_m,
                    *lonlat,
                    battery,
                    cells,
                ]
            )
    return out.getvalue()
