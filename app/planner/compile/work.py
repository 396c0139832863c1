"""The work of validating a scenario, counted from its input before anything expensive runs.

Validating a mission compiles it (:func:`app.planner.compile.instance.build_instance`): the
document is parsed, a polygon area projected, the area rasterised, and every free cell given its
neighbours, distances and, per fleet entry, its energies. The count here is in units of one point
test of the rasterisation (one cell centre tested against one prepared geometry), the cost that
``PlannerLimits.max_raster_work`` already counts; every other step is counted by its cost relative
to a point test, measured on the benchmark machine (CPU of validating the worst cases of
``bench/validation_cost.py`` with one term changed at a time, 2 cores):

- rasterising: :func:`app.planner.compile.grid.raster_work` units (grid cells plus each obstacle's
  window), about 0.07 us each;
- each free cell (at most the grid's cells and ``max_cells``, as free cells are known only after
  rasterising): :data:`CELL_UNITS` (parsing, the grid's index and neighbours, distances: 2.6 us);
- with a base station, each free cell of each fleet entry: :data:`ENTRY_CELL_UNITS` (its exact
  transmission energy: 1.05 us);
- each GeoJSON position: :data:`POSITION_UNITS` (parsing, projection, validity, the point tests
  against a longer ring: 9.7 us);
- each blocked cell: :data:`BLOCKED_CELL_UNITS` (1 us); each obstacle: :data:`OBSTACLE_UNITS`
  (its model, box and window, not measured alone: a generous 14 us); each motion point or
  component of an inline profile: :data:`PROFILE_ITEM_UNITS` (0.4 us).

``PlannerLimits.max_validation_work`` bounds one request: a mission's count, or the sum over a
study's points (each point is validated as a mission). Like every limit here it is a count, so
the same request gets the same answer on any machine, loaded or not.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.planner.types.errors import LimitExceededError
from app.planner.types.limits import PlannerLimits
from app.planner.types.profiles import EnergyProfile
from app.planner.types.scenario import GeoJSONPolygon, MixedFleet, PolygonArea, Scenario

CELL_UNITS = 40
ENTRY_CELL_UNITS = 15
POSITION_UNITS = 140
BLOCKED_CELL_UNITS = 15
OBSTACLE_UNITS = 200
PROFILE_ITEM_UNITS = 6
PATH_POINT_UNITS = 115
"""A replan reads its parent's plan: each point of a robot's path costs about 8 us to read and
validate (a plan of 100 robots over 5,000 instants, 47 MB, took 4 s)."""
REPORTED_CELL_UNITS = BLOCKED_CELL_UNITS
"""A replan's reported explored cell is parsed as a blocked cell is."""


@dataclass(frozen=True)
class ValidationWork:
    """One scenario's validation work, by what it is spent on (units of one point test)."""

    raster: int
    """Point tests of rasterising (grid cells plus obstacle windows)."""
    cells: int
    """The free cells' grid, distance and energy work (with a base station, per fleet entry)."""
    positions: int
    """Parsing and projecting the GeoJSON positions."""
    listed: int
    """Parsing the blocked cells, obstacles and inline profiles' items."""

    @property
    def total(self) -> int:
        return self.raster + self.cells + self.positions + self.listed

    def describe(self) -> str:
        return (
            f"rasterising {self.raster}, free cells {self.cells}, positions {self.positions}, "
            f"blocked cells, obstacles and profile items {self.listed}"
        )


def _profile_items(scenario: Scenario) -> int:
    """Motion points and components of the fleet's inline profiles."""
    fleet = scenario.fleet
    refs = [e.profile for e in fleet.mix] if isinstance(fleet, MixedFleet) else [fleet.profile]
    return sum(
        len(p.motion_w_at_mps) + len(p.sensing_components_w or {}) + len(p.optional_components_w or {})
        for p in refs
        if isinstance(p, EnergyProfile)
    )


def _positions(scenario: Scenario) -> int:
    rings = list(scenario.area.polygon.coordinates) if isinstance(scenario.area, PolygonArea) else []
    rings += [ring for o in scenario.obstacles if isinstance(o, GeoJSONPolygon) for ring in o.coordinates]
    return sum(len(ring) for ring in rings)


def validation_work(
    scenario: Scenario, cols: int, rows: int, raster: int, limits: PlannerLimits
) -> ValidationWork:
    """The work of compiling ``scenario`` onto a ``cols`` x ``rows`` grid that takes ``raster``
    point tests to rasterise (:func:`app.planner.compile.grid.scenario_work` finds them from the
    scenario's extents)."""
    cells = min(cols * rows, limits.max_cells)
    entries = len(scenario.fleet.mix) if isinstance(scenario.fleet, MixedFleet) else 1
    per_cell = CELL_UNITS + (ENTRY_CELL_UNITS * entries if scenario.base_station is not None else 0)
    return ValidationWork(
        raster=raster,
        cells=cells * per_cell,
        positions=POSITION_UNITS * _positions(scenario),
        listed=BLOCKED_CELL_UNITS * len(scenario.blocked_cells)
        + OBSTACLE_UNITS * len(scenario.obstacles)
        + PROFILE_ITEM_UNITS * _profile_items(scenario),
    )


def check_validation_work(work: ValidationWork, scenario: Scenario, limits: PlannerLimits) -> None:
    """A scenario's validation work against ``max_validation_work`` (LimitExceededError naming
    the field that costs the most)."""
    if work.total <= limits.max_validation_work:
        return
    # The field to change: larger cells cut the grid's work, the rest is the input's own size.
    parts: list[tuple[int, tuple[str | int, ...]]] = [
        (work.raster + work.cells, ("cell_size_m",)),
        (work.positions, ("area",)),
        (work.listed, ("blocked_cells",) if scenario.blocked_cells else ("obstacles",)),
    ]
    loc = max(parts, key=lambda part: part[0])[1]
    what = f"validating this scenario takes {work.total} work units ({work.describe()})"
    raise LimitExceededError.of(loc, what, limits.max_validation_work, "max_validation_work")


def check_replan_work(
    scenario_work: ValidationWork, path_points: int, explored_cells: int, limits: PlannerLimits
) -> int:
    """A replan's validation work: its parent's scenario compiled again, the parent plan's
    ``path_points`` read, the report's ``explored_cells`` parsed; LimitExceededError (at
    ``robots``, the parent plan's) above ``max_validation_work``. The total, when within it."""
    plan_units = PATH_POINT_UNITS * path_points
    total = scenario_work.total + plan_units + REPORTED_CELL_UNITS * explored_cells
    if total > limits.max_validation_work:
        what = (
            f"replanning takes {total} work units: the parent plan's {path_points} path points "
            f"{plan_units}, its scenario {scenario_work.total}, the explored cells reported "
            f"{REPORTED_CELL_UNITS * explored_cells}"
        )
        raise LimitExceededError.of(("robots",), what, limits.max_validation_work, "max_validation_work")
    return total
