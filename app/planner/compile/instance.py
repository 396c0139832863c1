"""Compile a scenario into the data of RP(T, R, kappa): grid, instants, target, energy.

Time (paper Sec. IV): N = floor(TRT / epoch_s) instants t_1..t_N; t_1 is deployment (0 s), t_i is
at (i - 1) * epoch_s. Target (eq. 1): K = ceil(ERR * F) of the F free cells explored by t_N.
Both come from the decimal values as written, in exact arithmetic (:mod:`app.planner.types.timebase`):
0.7 * 10 is 7, not 7.000000000000001, and 600 s of epochs 100 m / 1.5 m/s is 9 instants, not 8.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction

from app.planner.compile.energy import EnergyModel, build_energy_model, tx_ratios
from app.planner.compile.grid import Grid, build_grid, locate_point, point_cell, start_cell
from app.planner.compile.robots import Composition, LaunchPoint, Robot, RobotKind
from app.planner.types.errors import FieldIssue, InvalidScenarioError, LimitExceededError, PlannerError
from app.planner.types.limits import PlannerLimits
from app.planner.types.profiles import EnergyProfile, builtin_profiles
from app.planner.types.scenario import (
    EnergyHorizon,
    FleetObjective,
    MixedFleet,
    Scenario,
    StartPoint,
    check_input_sizes,
)
from app.planner.types.timebase import exact, instants, required_cells, seconds


@dataclass(frozen=True)
class Instance:
    scenario: Scenario
    grid: Grid
    kinds: tuple[RobotKind, ...]
    """The fleet's entries (one for the paper's single-profile fleet)."""
    launch: tuple[LaunchPoint, ...]
    """Where robots may start (one, without a limit, for ``start``)."""
    epoch_s: float
    epoch: Fraction
    """epoch_s, exact."""
    instants: int
    """N"""
    required_cells: int
    """K"""
    distance: list[int]
    """Moves from the nearest start (launch point or robot in the field) to each cell (-1 when
    unreachable)."""
    field: tuple[Robot, ...] = ()
    """Robots already in the field (replanning): in every trial, before the robots sent."""
    explored_at_start: frozenset[int] = frozenset()
    """Cells explored at the first instant besides the cells robots start at (replanning)."""
    time_offset: Fraction = Fraction(0)
    """Time of the first instant since deployment (the replan's elapsed_s; 0 for a mission)."""
    first_robot_id: int = 1
    """The id of the first robot sent (after every robot deployed so far, when replanning)."""
    replanning: bool = False
    """A replan: sending nobody is a composition too (the robots in the field, or the cells
    explored so far, may already meet the target)."""

    def time_s(self, t: int) -> float:
        """Seconds from deployment of 0-based instant t."""
        return float(self.time_offset + t * self.epoch) if self.time_offset else seconds(t, self.epoch)

    @property
    def energy_horizon(self) -> EnergyHorizon:
        """Until when robots draw their fixed power (:mod:`app.planner.compile.horizon`)."""
        return self.scenario.energy_horizon

    @property
    def objective(self) -> FleetObjective:
        """The order of the composition search (always "robots" for a single-profile fleet)."""
        fleet = self.scenario.fleet
        return fleet.objective if isinstance(fleet, MixedFleet) else "robots"

    @property
    def launch_capacity(self) -> int | None:
        """Most robots the launch points take together (None: no limit)."""
        if any(p.max_robots is None for p in self.launch):
            return None
        return sum(p.max_robots or 0 for p in self.launch)

    @property
    def fleet_available(self) -> int:
        """TFS: robots of every kind that may be sent."""
        return sum(kind.available for kind in self.kinds)

    @property
    def single_kind(self) -> RobotKind:
        """The fleet's one kind (the stages that do not plan mixed fleets ask for it)."""
        if len(self.kinds) != 1:
            raise PlannerError(f"this stage plans one robot kind, not {len(self.kinds)}")
        return self.kinds[0]

    @property
    def profile(self) -> EnergyProfile:
        return self.single_kind.profile

    @property
    def energy(self) -> EnergyModel:
        return self.single_kind.energy

    @property
    def start(self) -> int:
        """The one launch cell (the stages that do not plan several launch points ask for it)."""
        if len(self.launch) != 1:
            raise PlannerError(f"this stage plans one start, not {len(self.launch)} launch points")
        return self.launch[0].cell

    def robots(self, counts: Composition) -> tuple[Robot, ...]:
        """The robots of a trial sending ``counts[i]`` of kind i: the robots in the field, then
        kind by kind the ones sent, each with a full battery and every launch cell as a possible
        start."""
        starts = tuple(point.cell for point in self.launch)
        return self.field + tuple(
            Robot(i, starts, kind.energy.battery_j)
            for i, kind in enumerate(self.kinds)
            for _ in range(counts[i])
        )


def _resolve(
    ref: str | EnergyProfile, profiles: Mapping[str, EnergyProfile], loc: tuple[str | int, ...]
) -> EnergyProfile:
    """An inline profile, or the one named: ``profiles`` first, then the built-in ones. Looked up
    by name only, so a lazy mapping of a tenant's stored profiles reads just the ones named."""
    if isinstance(ref, EnergyProfile):
        return ref
    if ref in profiles:
        return profiles[ref]
    builtin = builtin_profiles()
    if ref not in builtin:
        known = sorted(set(profiles) | set(builtin))
        raise InvalidScenarioError.single(
            (*loc, "profile"), f"unknown energy profile {ref!r}; known profiles: {', '.join(known)}"
        )
    return builtin[ref]


@dataclass(frozen=True)
class _Entry:
    profile: EnergyProfile
    available: int
    cost: Fraction
    loc: tuple[str | int, ...]


def fleet_entries(scenario: Scenario, profiles: Mapping[str, EnergyProfile] | None) -> list[_Entry]:
    """The fleet's entries with their profiles resolved (one for the single-profile form)."""
    known: Mapping[str, EnergyProfile] = profiles if profiles is not None else {}
    fleet = scenario.fleet
    if isinstance(fleet, MixedFleet):
        return [
            _Entry(
                _resolve(e.profile, known, ("fleet", "mix", i)),
                e.available,
                exact(e.cost),
                ("fleet", "mix", i),
            )
            for i, e in enumerate(fleet.mix)
        ]
    return [_Entry(_resolve(fleet.profile, known, ("fleet",)), fleet.available, Fraction(1), ("fleet",))]


def resolve_profile(scenario: Scenario, profiles: Mapping[str, EnergyProfile] | None) -> EnergyProfile:
    """The profile of a single-profile fleet (the first entry's of a mix)."""
    return fleet_entries(scenario, profiles)[0].profile


def _launch_points(grid: Grid, scenario: Scenario) -> tuple[LaunchPoint, ...]:
    """``launch_points`` (or ``start``) as cells; two in one cell is an error."""
    if scenario.launch_points is None:
        return (LaunchPoint(start_cell(grid, scenario), None, None),)
    points: list[LaunchPoint] = []
    seen: dict[int, int] = {}
    issues: list[FieldIssue] = []
    for i, point in enumerate(scenario.launch_points):
        try:
            cell = point_cell(grid, scenario, point, ("launch_points", i))
        except InvalidScenarioError as exc:
            issues.extend(exc.issues)
            continue
        if cell in seen:
            col, row = grid.cells[cell]
            issues.append(
                FieldIssue(
                    ("launch_points", i),
                    f"in cell [{col}, {row}], as launch point {seen[cell]}: give each cell once",
                )
            )
            continue
        seen[cell] = i
        points.append(LaunchPoint(cell, point.name or f"launch point {i + 1}", point.max_robots))
    if issues:
        raise InvalidScenarioError(issues)
    return tuple(points)


def build_instance(
    scenario: Scenario,
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
) -> Instance:
    """Check everything that needs more than one field, and compile the planning data."""
    limits = limits or PlannerLimits()
    entries = fleet_entries(scenario, profiles)
    issues: list[FieldIssue] = []
    for entry in entries:
        profile = entry.profile
        if scenario.speed_mps > profile.max_speed_mps:
            issues.append(
                FieldIssue(
                    ("speed_mps",),
                    f"{scenario.speed_mps:g} m/s is above the maximum speed of profile "
                    f"{profile.name!r} ({profile.max_speed_mps:g} m/s)",
                )
            )
    epoch = scenario.epoch
    epoch_s = float(epoch)
    if not 0 < epoch_s < math.inf:
        # cell_size_m / speed_mps underflows (or overflows) a float: no epoch to plan in.
        where = ("epoch_s",) if scenario.epoch_s is not None else ("cell_size_m",)
        raise InvalidScenarioError.single(
            where,
            f"the epoch cell_size_m / speed_mps = {scenario.cell_size_m:g} / {scenario.speed_mps:g} "
            "is not a representable positive number of seconds",
        )
    n = instants(scenario.target_response_time_s, epoch)
    if n < 1:
        issues.append(
            FieldIssue(
                ("target_response_time_s",),
                f"{scenario.target_response_time_s:g} s is shorter than one epoch ({epoch_s:g} s)",
            )
        )
    if issues:
        raise InvalidScenarioError(issues)
    limit_issues: list[FieldIssue] = []
    if n > limits.max_instants:
        limit_issues.append(
            FieldIssue(
                ("target_response_time_s",),
                f"{n} instants (TRT / epoch_s) exceed the configured limit of {limits.max_instants}",
            )
        )
    total = sum(entry.available for entry in entries)
    if total > limits.max_fleet_size:
        fleet_loc: tuple[str | int, ...] = (
            ("fleet", "available") if len(entries) == 1 and entries[0].loc == ("fleet",) else ("fleet", "mix")
        )
        limit_issues.append(
            FieldIssue(fleet_loc, f"{total} robots exceed the configured limit of {limits.max_fleet_size}")
        )
    if limit_issues:
        raise LimitExceededError(limit_issues)
    check_input_sizes(scenario, limits)
    grid = build_grid(scenario, limits)
    launch = _launch_points(grid, scenario)
    bs = scenario.base_station
    base_m = None
    if bs is not None:
        base_m = locate_point(
            grid, StartPoint(x_m=bs.x_m, y_m=bs.y_m, lon=bs.lon, lat=bs.lat), ("base_station",)
        )
    # The base station's factor of P_TX per cell is the same for every fleet entry.
    ratios = None
    if bs is not None and base_m is not None:
        ratios = tx_ratios(grid, base_m, bs.reference_distance_m, bs.path_loss_exponent)
    kinds = tuple(
        RobotKind(
            profile=entry.profile,
            energy=build_energy_model(entry.profile, grid, scenario.speed_mps, epoch, ratios),
            available=entry.available,
            cost=entry.cost,
            loc=entry.loc,
        )
        for entry in entries
    )
    return Instance(
        scenario=scenario,
        grid=grid,
        kinds=kinds,
        launch=launch,
        epoch_s=epoch_s,
        epoch=epoch,
        instants=n,
        required_cells=required_cells(scenario.exploration_rate, grid.free_count),
        distance=grid.distances_from(*(p.cell for p in launch)),
    )


def paper_model_binaries(instance: Instance, robots: int) -> int:
    """Binaries of RP(T, R, kappa) after pruning unreachable l and e (for the size limit)."""
    n = instance.instants
    reach = sum(n - d for d in instance.distance if 0 <= d < n)
    return robots * reach + reach + n
