"""What a map of a plan shows, in one frame: the area, the obstacles, every free cell with the
instant it is first explored, the start or launch points and each robot's position per instant.

The dashboard draws this document as it is: in the local frame (metres, x east, y north, origin
at the area's south-west corner) or, for a georeferenced scenario, in WGS84 lon/lat. Cells are
squares in the local frame; in lon/lat each cell's corners are the lattice points ``corners``
(row-major, ``(rows + 1) x (cols + 1)``), so that a cell is drawn where the planner put it
whatever the projection. A cell is first explored at the first instant a robot is in it (eqs.
4-6); cells a replan counted as explored before its first instant are not in its plan's paths
and show as unexplored.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from app.planner.compile.geo import LocalFrame
from app.planner.compile.grid import build_grid
from app.planner.types.errors import GeoreferenceError
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario

MapFrame = Literal["local", "lonlat"]
Position = tuple[float, float]
Ring = list[Position]
_DECIMALS = 7


class MapSite(BaseModel):
    kind: Literal["start", "launch_point"]
    name: str | None = None
    position: Position


class MapRobot(BaseModel):
    robot_id: int
    profile: str | None
    positions: list[Position] = Field(description="The robot's position at each instant of its path.")


class PlanMap(BaseModel):
    """A plan as a map draws it (see the module docstring)."""

    frame: MapFrame = Field(description="local: x_m/y_m in metres; lonlat: WGS84 [lon, lat].")
    georeferenced: bool = Field(description="Whether the scenario can also be drawn in lon/lat.")
    cell_size_m: float
    cols: int
    rows: int
    instants: int
    times_s: list[float] = Field(description="Time of each instant since deployment [s].")
    area: list[list[Ring]] = Field(description="Polygons, each a list of rings (the first exterior).")
    obstacles: list[list[Ring]]
    cells: list[tuple[int, int, int | None]] = Field(
        description="Every free cell as [col, row, the instant it is first explored, or null]."
    )
    corners: list[Position] | None = Field(
        default=None,
        description="lon/lat only: the grid's corner lattice, row-major, (rows + 1) x (cols + 1) points.",
    )
    sites: list[MapSite]
    robots: list[MapRobot]


def _polygons(geom: BaseGeometry) -> list[Polygon]:
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return []


def _first_explored(plan: Plan) -> dict[tuple[int, int], int]:
    first: dict[tuple[int, int], int] = {}
    for robot in plan.robots:
        for point in robot.path:
            cell = (point.col, point.row)
            if point.instant < first.get(cell, point.instant + 1):
                first[cell] = point.instant
    return first


class _Projector:
    def __init__(self, frame: LocalFrame | None) -> None:
        self.frame = frame

    def points(self, xy: Any) -> list[Position]:
        array = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.frame is not None:
            array = self.frame.to_lonlat_array(array)
        return [(round(float(a), _DECIMALS), round(float(b), _DECIMALS)) for a, b in array]

    def polygons(self, geom: BaseGeometry) -> list[list[Ring]]:
        return [
            [self.points(p.exterior.coords), *(self.points(h.coords) for h in p.interiors)]
            for p in _polygons(geom)
        ]


def plan_map(plan: Plan, scenario: Scenario, limits: PlannerLimits, frame: MapFrame = "local") -> PlanMap:
    """The map of ``plan`` (of ``scenario``) in ``frame``; GeoreferenceError for lon/lat of a
    scenario that has no georeference."""
    grid = build_grid(scenario, limits)
    if frame == "lonlat" and grid.frame is None:
        raise GeoreferenceError(
            "a lon/lat map needs a georeferenced scenario: give area.origin (lon/lat of the south-west "
            "corner) or a polygon area"
        )
    project = _Projector(grid.frame if frame == "lonlat" else None)
    first = _first_explored(plan)
    corners = None
    if frame == "lonlat":
        s = grid.cell_size_m
        lattice = [(c * s, r * s) for r in range(grid.rows + 1) for c in range(grid.cols + 1)]
        corners = project.points(lattice)
    if plan.launch_points is not None:
        sites = [
            MapSite(kind="launch_point", name=p.name, position=project.points([(p.x_m, p.y_m)])[0])
            for p in plan.launch_points
        ]
    else:
        start = plan.start or (plan.robots[0].path[0] if plan.robots else None)
        at = [] if start is None else project.points([(start.x_m, start.y_m)])
        sites = [MapSite(kind="start", position=p) for p in at]
    return PlanMap(
        frame=frame,
        georeferenced=grid.frame is not None,
        cell_size_m=grid.cell_size_m,
        cols=grid.cols,
        rows=grid.rows,
        instants=plan.grid.instants,
        times_s=[t.time_s for t in plan.timeline],
        area=project.polygons(grid.area_local),
        obstacles=[ring for o in grid.obstacles_local for ring in project.polygons(o)],
        cells=[(c, r, first.get((c, r))) for c, r in grid.cells],
        corners=corners,
        sites=sites,
        robots=[
            MapRobot(
                robot_id=robot.robot_id,
                profile=robot.profile,
                positions=project.points([(p.x_m, p.y_m) for p in robot.path]),
            )
            for robot in plan.robots
        ],
    )
