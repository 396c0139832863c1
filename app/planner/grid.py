"""Rasterise the area into a grid of cells (paper Sec. IV: the grid G of area units g_{a,b}).

A cell (col, row) spans [col*s, (col+1)*s) x [row*s, (row+1)*s) in the local frame. It is free
when its centre lies in the closed area and outside every closed obstacle, and it is not listed in
``blocked_cells``. Free cells are numbered 0..F-1 in (row, col) order.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import shapely
from shapely import intersects_xy
from shapely.geometry import Polygon, box
from shapely.geometry.base import BaseGeometry

from app.planner.errors import FieldIssue, InvalidScenarioError
from app.planner.geo import LocalFrame
from app.planner.scenario import (
    GeoJSONPolygon,
    PolygonArea,
    RectangleArea,
    RectangleObstacle,
    Scenario,
    StartPoint,
)

Cell = tuple[int, int]
"""(col, row)."""


@dataclass(frozen=True)
class Grid:
    cols: int
    rows: int
    cell_size_m: float
    cells: list[Cell]
    """Free cells, index -> (col, row), in (row, col) order."""
    connectivity: int
    area_local: BaseGeometry
    obstacles_local: list[BaseGeometry]
    frame: LocalFrame | None
    index: dict[Cell, int] = field(init=False)
    neighbours: list[list[int]] = field(init=False)
    """Free neighbours of each cell (excluding the cell itself)."""

    def __post_init__(self) -> None:
        index = {cell: i for i, cell in enumerate(self.cells)}
        object.__setattr__(self, "index", index)
        steps = _STEPS_8 if self.connectivity == 8 else _STEPS_4
        neighbours = [
            [index[(c + dc, r + dr)] for dc, dr in steps if (c + dc, r + dr) in index] for c, r in self.cells
        ]
        object.__setattr__(self, "neighbours", neighbours)

    @property
    def free_count(self) -> int:
        return len(self.cells)

    def centre_m(self, i: int) -> tuple[float, float]:
        c, r = self.cells[i]
        return (c + 0.5) * self.cell_size_m, (r + 0.5) * self.cell_size_m

    def is_diagonal(self, i: int, j: int) -> bool:
        (c0, r0), (c1, r1) = self.cells[i], self.cells[j]
        return c0 != c1 and r0 != r1

    def distances_from(self, source: int) -> list[int]:
        """Moves needed to reach each free cell from ``source`` (BFS; unreachable = -1)."""
        dist = [-1] * len(self.cells)
        dist[source] = 0
        queue = deque([source])
        while queue:
            i = queue.popleft()
            for j in self.neighbours[i]:
                if dist[j] < 0:
                    dist[j] = dist[i] + 1
                    queue.append(j)
        return dist


_STEPS_4 = [(1, 0), (-1, 0), (0, 1), (0, -1)]
_STEPS_8 = [*_STEPS_4, (1, 1), (1, -1), (-1, 1), (-1, -1)]


def _polygon_from_geojson(poly: GeoJSONPolygon) -> Polygon:
    exterior, *holes = poly.coordinates
    return Polygon(exterior, holes)


def local_geometry(
    scenario: Scenario,
) -> tuple[BaseGeometry, list[BaseGeometry], LocalFrame | None]:
    """The area and obstacles in the local frame, and the frame's link to WGS84 if any."""
    area = scenario.area
    if isinstance(area, RectangleArea):
        frame = LocalFrame(area.origin.lon, area.origin.lat) if area.origin else None
        area_local: BaseGeometry = box(0.0, 0.0, area.width_m, area.height_m)
        obstacles = [
            box(o.x_m, o.y_m, o.x_m + o.width_m, o.y_m + o.height_m)
            for o in scenario.obstacles
            if isinstance(o, RectangleObstacle)
        ]
        return area_local, obstacles, frame
    assert isinstance(area, PolygonArea)
    lonlat = _polygon_from_geojson(area.polygon)
    if not lonlat.is_valid:
        raise InvalidScenarioError.single(
            ("area", "polygon"), "the polygon is not valid (self-intersecting?)"
        )
    centre = lonlat.centroid
    projected_frame = LocalFrame(centre.x, centre.y)
    projected = shapely.transform(lonlat, projected_frame.to_local_array)
    minx, miny, _, _ = projected.bounds
    frame = projected_frame.shifted(minx, miny)
    area_local = shapely.transform(lonlat, frame.to_local_array)
    obstacles_local: list[BaseGeometry] = []
    for o in scenario.obstacles:
        if isinstance(o, RectangleObstacle):
            obstacles_local.append(box(o.x_m, o.y_m, o.x_m + o.width_m, o.y_m + o.height_m))
        else:
            geo = _polygon_from_geojson(o)
            obstacles_local.append(shapely.transform(geo, frame.to_local_array))
    return area_local, obstacles_local, frame


def build_grid(scenario: Scenario, max_cells: int) -> Grid:
    """Rasterise the scenario's area (cell centres, closed sets) into free cells."""
    area_local, obstacles, frame = local_geometry(scenario)
    s = scenario.cell_size_m
    _, _, maxx, maxy = area_local.bounds
    cols = max(1, math.ceil(maxx / s - 1e-9))
    rows = max(1, math.ceil(maxy / s - 1e-9))
    if cols * rows > 50 * max_cells:
        raise InvalidScenarioError.single(
            ("cell_size_m",),
            f"the area spans {cols} x {rows} = {cols * rows} cells of {s:g} m, far above the "
            f"configured limit of {max_cells} cells; use larger cells",
        )
    for i, (c, r) in enumerate(scenario.blocked_cells):
        if not (0 <= c < cols and 0 <= r < rows):
            raise InvalidScenarioError.single(
                ("blocked_cells", i), f"cell [{c}, {r}] is outside the {cols} x {rows} grid"
            )
    blocked = {(c, r) for c, r in scenario.blocked_cells}
    cells: list[Cell] = []
    for r in range(rows):
        ys = [(r + 0.5) * s] * cols
        xs = [(c + 0.5) * s for c in range(cols)]
        inside = intersects_xy(area_local, xs, ys)
        for c in range(cols):
            if not inside[c] or (c, r) in blocked:
                continue
            x, y = xs[c], ys[c]
            if any(intersects_xy(o, x, y) for o in obstacles):
                continue
            cells.append((c, r))
    if not cells:
        raise InvalidScenarioError.single(
            ("area",), "the area has no free cell (every cell centre is outside it or blocked)"
        )
    if len(cells) > max_cells:
        raise InvalidScenarioError.single(
            ("cell_size_m",),
            f"{len(cells)} free cells exceed the configured limit of {max_cells}; use larger cells",
        )
    return Grid(cols, rows, s, cells, scenario.connectivity, area_local, obstacles, frame)


def locate_point(grid: Grid, point: StartPoint, loc: tuple[str | int, ...]) -> tuple[float, float]:
    """Local (x, y) of a point given in x_m/y_m or lon/lat."""
    if point.x_m is not None and point.y_m is not None:
        return point.x_m, point.y_m
    if grid.frame is None or point.lon is None or point.lat is None:
        raise InvalidScenarioError.single(loc, "lon/lat needs a georeferenced area")
    return grid.frame.to_local(point.lon, point.lat)


def start_cell(grid: Grid, scenario: Scenario) -> int:
    """Index of the start cell: (floor(x/s), floor(y/s)), or the free cell with lowest (row, col)."""
    if scenario.start is None:
        return 0
    x, y = locate_point(grid, scenario.start, ("start",))
    s = grid.cell_size_m
    cell = (math.floor(x / s), math.floor(y / s))
    if cell in grid.index:
        return grid.index[cell]
    c, r = cell
    if not (0 <= c < grid.cols and 0 <= r < grid.rows) or not intersects_xy(grid.area_local, x, y):
        reason = f"({x:g}, {y:g}) m is outside the area"
    elif cell in {tuple(b) for b in scenario.blocked_cells}:
        reason = f"({x:g}, {y:g}) m is in blocked cell [{c}, {r}]"
    else:
        reason = f"({x:g}, {y:g}) m lies in cell [{c}, {r}], which is in an obstacle or outside the area"
    raise InvalidScenarioError([FieldIssue(("start",), reason)])
