"""Rasterise the area into a grid of cells (paper Sec. IV: the grid G of area units g_{a,b}).

A cell (col, row) spans [col*s, (col+1)*s) x [row*s, (row+1)*s) in the local frame. It is free
when its centre lies in the closed area and outside every closed obstacle, and it is not listed in
``blocked_cells``. Free cells are numbered 0..F-1 in (row, col) order.

Rasterising tests each cell centre against the area, and against each obstacle only the centres
within that obstacle's bounding box, vectorised over prepared geometries. Its work (tests made)
and the grid's size are checked from the extents before any test (``PlannerLimits``).

A polygon ring whose longitudes span more than 180 degrees crosses the antimeridian (no search
area is half the globe wide): its negative longitudes are read plus 360 degrees, so the ring is
one continuous range of longitudes, e.g. 179.9 to 180.1 for 179.9 to -179.9.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np
import numpy.typing as npt
import shapely
from shapely import intersects_xy
from shapely.geometry import Polygon, box
from shapely.geometry.base import BaseGeometry

from app.planner.compile.geo import LocalFrame
from app.planner.compile.work import ValidationWork, check_validation_work, validation_work
from app.planner.types.errors import FieldIssue, InvalidScenarioError, LimitExceededError
from app.planner.types.limits import PlannerLimits
from app.planner.types.scenario import (
    GeoJSONPolygon,
    PolygonArea,
    RectangleArea,
    RectangleObstacle,
    Scenario,
    StartPoint,
    cells_spanning,
    check_grid_cells,
)
from app.planner.types.timebase import exact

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

    @cached_property
    def centres_m(self) -> npt.NDArray[np.float64]:
        """The centre (x, y) [m] of every free cell, by index (an array of shape (cells, 2))."""
        cells = np.array(self.cells, dtype=np.float64).reshape(-1, 2)
        return (cells + 0.5) * self.cell_size_m

    def nearest_free(self, x_m: float, y_m: float) -> tuple[int, bool]:
        """The index of the free cell holding (x_m, y_m) (floor(x/s), floor(y/s)), and True; where
        that cell is not free, the free cell whose centre is nearest (ties: the lower index), and
        False."""
        cell = (math.floor(x_m / self.cell_size_m), math.floor(y_m / self.cell_size_m))
        if cell in self.index:
            return self.index[cell], True
        d2 = (self.centres_m[:, 0] - x_m) ** 2 + (self.centres_m[:, 1] - y_m) ** 2
        return int(np.argmin(d2)), False

    def centre_m(self, i: int) -> tuple[float, float]:
        c, r = self.cells[i]
        return (c + 0.5) * self.cell_size_m, (r + 0.5) * self.cell_size_m

    def is_diagonal(self, i: int, j: int) -> bool:
        (c0, r0), (c1, r1) = self.cells[i], self.cells[j]
        return c0 != c1 and r0 != r1

    def distances_from(self, *sources: int) -> list[int]:
        """Moves needed to reach each free cell from the nearest of ``sources`` (BFS;
        unreachable = -1)."""
        dist = [-1] * len(self.cells)
        for source in sources:
            dist[source] = 0
        queue = deque(dict.fromkeys(sources))
        while queue:
            i = queue.popleft()
            for j in self.neighbours[i]:
                if dist[j] < 0:
                    dist[j] = dist[i] + 1
                    queue.append(j)
        return dist


_STEPS_4 = [(1, 0), (-1, 0), (0, 1), (0, -1)]
_STEPS_8 = [*_STEPS_4, (1, 1), (1, -1), (-1, 1), (-1, -1)]


def crosses_antimeridian(poly: GeoJSONPolygon) -> bool:
    """True when the polygon's longitudes span more than 180 degrees (see the module docstring)."""
    lons = [lon for ring in poly.coordinates for lon, _ in ring]
    return max(lons) - min(lons) > 180


def _unwrapped(ring: list[tuple[float, float]]) -> list[tuple[float, float]]:
    return [(lon + 360 if lon < 0 else lon, lat) for lon, lat in ring]


def _polygon_from_geojson(poly: GeoJSONPolygon, unwrap: bool = False) -> Polygon:
    exterior, *holes = [_unwrapped(r) if unwrap else r for r in poly.coordinates]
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
    lonlat = _polygon_from_geojson(area.polygon, unwrap=crosses_antimeridian(area.polygon))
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
            # The projection is centred on the area, so an obstacle's longitudes on either side
            # of the antimeridian land on the right side of it without unwrapping.
            geo = _polygon_from_geojson(o, unwrap=crosses_antimeridian(o))
            obstacles_local.append(shapely.transform(geo, frame.to_local_array))
    return area_local, obstacles_local, frame


def grid_shape(area_local: BaseGeometry, cell_size_m: float) -> tuple[int, int]:
    """(cols, rows) of the bounding grid of the area (its south-west corner is the origin)."""
    _, _, maxx, maxy = area_local.bounds
    return cells_spanning(maxx, cell_size_m), cells_spanning(maxy, cell_size_m)


def _window(geom: BaseGeometry, s: float, cols: int, rows: int) -> tuple[range, range]:
    """Columns and rows whose cell centres may lie in ``geom``'s bounding box (one cell of
    margin for rounding; the test itself is exact)."""
    minx, miny, maxx, maxy = geom.bounds
    c0 = max(0, math.floor(minx / s - 0.5) - 1)
    c1 = min(cols, math.ceil(maxx / s - 0.5) + 2)
    r0 = max(0, math.floor(miny / s - 0.5) - 1)
    r1 = min(rows, math.ceil(maxy / s - 0.5) + 2)
    return range(c0, max(c0, c1)), range(r0, max(r0, r1))


def raster_work(obstacles: list[BaseGeometry], s: float, cols: int, rows: int) -> int:
    """Point-in-polygon tests of :func:`build_grid`: the grid's cells, plus each obstacle's window."""
    windows = [_window(o, s, cols, rows) for o in obstacles]
    return cols * rows + sum(len(c) * len(r) for c, r in windows)


def check_raster_limits(
    scenario: Scenario, cols: int, rows: int, obstacles: list[BaseGeometry], limits: PlannerLimits
) -> None:
    """The grid's size, the rasterisation's work and the whole validation's work against the
    limits (before rasterising)."""
    s = scenario.cell_size_m
    check_grid_cells(cols, rows, s, limits)
    work = raster_work(obstacles, s, cols, rows)
    if work > limits.max_raster_work:
        what = (
            f"{len(obstacles)} obstacles over a {cols} x {rows} grid take {work} point tests to "
            "rasterise (use fewer or smaller obstacles, or larger cells)"
        )
        raise LimitExceededError.of(("obstacles",), what, limits.max_raster_work, "max_raster_work")
    check_validation_work(validation_work(scenario, cols, rows, work, limits), scenario, limits)


def scenario_work(scenario: Scenario, limits: PlannerLimits) -> ValidationWork:
    """The validation work of ``scenario`` (:mod:`app.planner.compile.work`) from its extents:
    a polygon area and its obstacles are projected, nothing is rasterised (InvalidScenarioError
    when the polygon is not valid)."""
    area_local, obstacles, _ = local_geometry(scenario)
    s = scenario.cell_size_m
    cols, rows = grid_shape(area_local, s)
    return validation_work(scenario, cols, rows, raster_work(obstacles, s, cols, rows), limits)


def _centres(cols: range, rows: range, s: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    cc, rr = np.meshgrid(np.asarray(cols, dtype=np.float64), np.asarray(rows, dtype=np.float64))
    return (cc.ravel() + 0.5) * s, (rr.ravel() + 0.5) * s


def _polygon_free(
    area_local: BaseGeometry, obstacles: list[BaseGeometry], s: float, cols: int, rows: int
) -> npt.NDArray[np.bool_]:
    """Free cells of a projected polygon area: shapely's tests of the cell centres (floats)."""
    xs, ys = _centres(range(cols), range(rows), s)
    shapely.prepare(area_local)
    free: npt.NDArray[np.bool_] = np.asarray(intersects_xy(area_local, xs, ys), dtype=np.bool_).reshape(
        rows, cols
    )
    for obstacle in obstacles:
        wc, wr = _window(obstacle, s, cols, rows)
        if not wc or not wr:
            continue
        shapely.prepare(obstacle)
        ox, oy = _centres(wc, wr, s)
        inside = intersects_xy(obstacle, ox, oy).reshape(len(wr), len(wc))
        free[wr.start : wr.stop, wc.start : wc.stop] &= ~inside
    return free


def centres_within(low_m: Fraction, high_m: Fraction, step_m: Fraction, count: int) -> range:
    """Indices i in [0, count) whose centre (i + 1/2) * step_m lies in the closed
    [low_m, high_m], exactly (an obstacle edge through a centre covers it)."""
    first = math.ceil(low_m / step_m - Fraction(1, 2))
    last = math.floor(high_m / step_m - Fraction(1, 2))
    return range(max(0, first), min(count, last + 1))


def _rectangle_free(scenario: Scenario, area: RectangleArea, cols: int, rows: int) -> npt.NDArray[np.bool_]:
    """Free cells of a rectangle area with rectangle obstacles, in exact arithmetic."""
    s = exact(scenario.cell_size_m)
    zero = Fraction(0)
    free = np.zeros((rows, cols), dtype=np.bool_)
    in_c = centres_within(zero, exact(area.width_m), s, cols)
    in_r = centres_within(zero, exact(area.height_m), s, rows)
    free[in_r.start : in_r.stop, in_c.start : in_c.stop] = True
    for o in scenario.obstacles:
        if not isinstance(o, RectangleObstacle):
            continue
        x0, y0 = exact(o.x_m), exact(o.y_m)
        oc = centres_within(x0, x0 + exact(o.width_m), s, cols)
        orow = centres_within(y0, y0 + exact(o.height_m), s, rows)
        free[orow.start : orow.stop, oc.start : oc.stop] = False
    return free


def build_grid(scenario: Scenario, limits: PlannerLimits) -> Grid:
    """Rasterise the scenario's area (cell centres, closed sets) into free cells."""
    area_local, obstacles, frame = local_geometry(scenario)
    s = scenario.cell_size_m
    cols, rows = grid_shape(area_local, s)
    check_raster_limits(scenario, cols, rows, obstacles, limits)
    for i, (c, r) in enumerate(scenario.blocked_cells):
        if not (0 <= c < cols and 0 <= r < rows):
            raise InvalidScenarioError.single(
                ("blocked_cells", i), f"cell [{c}, {r}] is outside the {cols} x {rows} grid"
            )
    if isinstance(scenario.area, RectangleArea):
        free = _rectangle_free(scenario, scenario.area, cols, rows)
    else:
        free = _polygon_free(area_local, obstacles, s, cols, rows)
    for c, r in scenario.blocked_cells:
        free[r, c] = False
    cells: list[Cell] = [(int(c), int(r)) for r, c in zip(*np.nonzero(free), strict=True)]
    if not cells:
        raise InvalidScenarioError.single(
            ("area",), "the area has no free cell (every cell centre is outside it or blocked)"
        )
    if len(cells) > limits.max_cells:
        raise LimitExceededError.single(
            ("cell_size_m",),
            f"{len(cells)} free cells exceed the configured limit of {limits.max_cells}; use larger cells",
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
    return point_cell(grid, scenario, scenario.start, ("start",))


def point_cell(grid: Grid, scenario: Scenario, point: StartPoint, loc: tuple[str | int, ...]) -> int:
    """Index of the free cell (floor(x/s), floor(y/s)) holding ``point`` (the start's rule);
    InvalidScenarioError at ``loc`` when that cell is not free."""
    x, y = locate_point(grid, point, loc)
    step = exact(grid.cell_size_m)
    cell = (math.floor(exact(x) / step), math.floor(exact(y) / step))
    if cell in grid.index:
        return grid.index[cell]
    c, r = cell
    if not (0 <= c < grid.cols and 0 <= r < grid.rows) or not intersects_xy(grid.area_local, x, y):
        reason = f"({x:g}, {y:g}) m is outside the area"
    elif cell in {tuple(b) for b in scenario.blocked_cells}:
        reason = f"({x:g}, {y:g}) m is in blocked cell [{c}, {r}]"
    else:
        reason = f"({x:g}, {y:g}) m lies in cell [{c}, {r}], which is in an obstacle or outside the area"
    raise InvalidScenarioError([FieldIssue(loc, reason)])
