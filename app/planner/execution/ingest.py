"""A batch of field reports checked against the plan and tracked on its grid.

Each report becomes a :class:`TrackedReport`: its time in seconds since the deployment t0, its
position in the plan's local frame and the free cell it is tracked at, its charge in joules.
A batch with any report the plan rules out is refused whole (:class:`InvalidScenarioError`
naming ``reports.<i>.<field>`` for each), so a client can drop those and send the rest:

- a robot the plan (or a replan it followed) does not have;
- a position farther from the area than ``position_tolerance_m``, or lon/lat for an area
  that is not georeferenced;
- a time before t0 or after now by more than ``clock_skew_s`` (one within the skew before t0
  is read as t0);
- a charge above the robot's capacity (its profile's ``battery_j``);
- an explored cell outside the grid.

A position inside the area but not in a free cell (an obstacle, a blocked cell: localisation
error makes that common) is kept, marked ``on_obstacle``, and tracked at the nearest free cell
(cell centres, Euclidean). Explored cells that are not free are kept in the report and not
counted as explored.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime

from shapely import Point, intersects_xy

from app.planner.compile.grid import Cell, Grid, locate_point
from app.planner.execution.rules import ExecutionRules
from app.planner.types.errors import FieldIssue, InvalidScenarioError
from app.planner.types.execution import FieldReport, ReportBatch


@dataclass(frozen=True)
class TrackedReport:
    """A report as it is stored and tracked."""

    robot_id: int
    seq: int
    t_s: float
    """Seconds since the deployment t0."""
    x_m: float
    y_m: float
    cell: Cell
    """The free cell (col, row) it is tracked at."""
    on_obstacle: bool
    """The position is not in a free cell (``cell`` is the nearest free one)."""
    battery_j: float
    state: str
    explored_cells: tuple[Cell, ...] | None
    errors: tuple[dict[str, str | None], ...] = field(default=())

    @property
    def fatal(self) -> bool:
        return any(e.get("level") == "fatal" for e in self.errors)

    def free_cells(self, grid: Grid) -> set[Cell]:
        """The cells this report shows explored: its own and the free ones it lists."""
        cells = {self.cell}
        cells.update(c for c in self.explored_cells or () if c in grid.index)
        return cells


@dataclass(frozen=True)
class FieldContext:
    """What the reports are checked against: the plan's grid, its robots' capacities, t0 and now."""

    grid: Grid
    capacities_j: Mapping[int, float]
    """robot_id -> battery capacity [J] of every robot the execution knows."""
    started_at: datetime
    time_scale: float
    """Execution seconds per wall-clock second (a report's timestamp is converted with it)."""
    now_s: float
    """Seconds since t0 now."""
    rules: ExecutionRules


def normalise(batch: ReportBatch, context: FieldContext) -> list[TrackedReport]:
    """The batch tracked on the grid, in its order; InvalidScenarioError naming every report
    (and field) the plan rules out, when there is any."""
    issues: list[FieldIssue] = []
    tracked: list[TrackedReport] = []
    for i, report in enumerate(batch.reports):
        found: list[FieldIssue] = []
        result = _track(report, ("reports", i), context, found)
        issues.extend(found)
        if result is not None and not found:
            tracked.append(result)
    if issues:
        raise InvalidScenarioError(issues)
    return tracked


def _track(
    report: FieldReport, loc: tuple[str | int, ...], context: FieldContext, issues: list[FieldIssue]
) -> TrackedReport | None:
    capacity = context.capacities_j.get(report.robot_id)
    if capacity is None:
        known = ", ".join(str(r) for r in sorted(context.capacities_j))
        issues.append(
            FieldIssue((*loc, "robot_id"), f"no robot {report.robot_id} in the plan (robots {known})")
        )
    t_s = _time_s(report, loc, context, issues)
    position = _position(report, loc, context, issues)
    battery_j = _battery_j(report, loc, capacity, issues)
    cells = _explored(report, loc, context.grid, issues)
    if capacity is None or t_s is None or position is None or battery_j is None or issues:
        return None
    x_m, y_m = position
    index, inside = context.grid.nearest_free(x_m, y_m)
    cell = context.grid.cells[index]
    return TrackedReport(
        robot_id=report.robot_id,
        seq=report.seq,
        t_s=t_s,
        x_m=x_m,
        y_m=y_m,
        cell=cell,
        on_obstacle=not inside,
        battery_j=battery_j,
        state=report.state,
        explored_cells=cells,
        errors=tuple(e.model_dump() for e in report.errors),
    )


def _time_s(
    report: FieldReport, loc: tuple[str | int, ...], context: FieldContext, issues: list[FieldIssue]
) -> float | None:
    if report.timestamp is not None:
        name = "timestamp"
        t_s = (report.timestamp - context.started_at).total_seconds() * context.time_scale
    else:
        name = "t_s"
        assert report.t_s is not None
        t_s = report.t_s
    skew = context.rules.clock_skew_s
    if t_s < -skew:
        issues.append(FieldIssue((*loc, name), f"{-t_s:.3f} s before the deployment (t0)"))
        return None
    if t_s > context.now_s + skew:
        issues.append(
            FieldIssue(
                (*loc, name),
                f"{t_s - context.now_s:.3f} s in the future (the clock skew allowed is {skew:g} s)",
            )
        )
        return None
    return max(0.0, t_s)


def _position(
    report: FieldReport, loc: tuple[str | int, ...], context: FieldContext, issues: list[FieldIssue]
) -> tuple[float, float] | None:
    grid = context.grid
    name = "x_m" if report.x_m is not None else "lon"
    try:
        x_m, y_m = locate_point(grid, report, (*loc, name))
    except InvalidScenarioError as exc:
        issues.extend(exc.issues)
        return None
    if intersects_xy(grid.area_local, x_m, y_m):
        return x_m, y_m
    off_m = grid.area_local.distance(Point(x_m, y_m))
    tolerance = context.rules.position_tolerance_m
    if off_m > tolerance:
        issues.append(
            FieldIssue(
                (*loc, name),
                f"({x_m:.1f}, {y_m:.1f}) m is {off_m:.1f} m outside the area (tolerance {tolerance:g} m)",
            )
        )
        return None
    return x_m, y_m


def _battery_j(
    report: FieldReport, loc: tuple[str | int, ...], capacity: float | None, issues: list[FieldIssue]
) -> float | None:
    battery = report.battery
    if capacity is None:
        return None
    if battery.percent is not None:
        return battery.percent / 100.0 * capacity
    assert battery.charge_j is not None
    if battery.charge_j > capacity * (1 + 1e-9):
        issues.append(
            FieldIssue(
                (*loc, "battery", "charge_j"), f"{battery.charge_j:g} J is above the capacity {capacity:g} J"
            )
        )
        return None
    return battery.charge_j


def _explored(
    report: FieldReport, loc: tuple[str | int, ...], grid: Grid, issues: list[FieldIssue]
) -> tuple[Cell, ...] | None:
    if report.explored_cells is None:
        return None
    for j, (col, row) in enumerate(report.explored_cells):
        if col >= grid.cols or row >= grid.rows:
            issues.append(
                FieldIssue(
                    (*loc, "explored_cells", j),
                    f"[{col}, {row}] is outside the {grid.cols} x {grid.rows} grid",
                )
            )
            return None
    return tuple((col, row) for col, row in report.explored_cells)
