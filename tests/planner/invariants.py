"""Invariant checks run on every plan the tests produce, recomputed from the scenario alone.

The grid, the horizon, the target and the energy model come from :mod:`tests.planner.oracle`
(written from the specification, independent of ``app/planner``'s own grid and energy code).

``cells_explored`` of a robot is checked as the number of transitions in which that robot entered a
cell that was unexplored at the previous instant, i.e. the transitions in which it paid sensing.
Two robots entering the same unexplored cell in the same transition both paid, so that cell counts
for both; the start cell, explored at t_1 without sensing, counts for no robot.

Batteries are recomputed from the paths under the scenario's ``energy_horizon`` (the rules are in
:mod:`tests.planner.oracle`'s docstring, see :func:`battery_series`); with ``"completion"`` and
``"last_move"`` the paths must also stand still from the completion instant on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime, timedelta
from fractions import Fraction
from itertools import pairwise
from typing import Any

from app.planner.types.plan import Plan, RobotPlan
from app.planner.types.scenario import MixedFleet, Scenario, parse_scenario
from tests.planner.oracle import Cell, EnergyHorizon, Spec, SpecEnergy, build_spec
from tests.planner.oracle_fleet import FleetSetup, read_fleet_scenario

_REL_TOL = 1e-6
_NEG_TOL = 1e-6

_FEASIBLE_OUTCOMES = ("feasible", "optimal")
_INFEASIBLE_OUTCOMES = ("infeasible", "infeasible_by_bound")


def _close(a: float, b: float, scale: float = 1.0) -> bool:
    return math.isclose(a, b, rel_tol=_REL_TOL, abs_tol=_REL_TOL * max(1.0, scale))


def _as_scenario(scenario: Scenario | Mapping[str, Any]) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else parse_scenario(dict(scenario))


def _single_form(sc: Scenario) -> dict[str, Any]:
    """The scenario with its first fleet entry as the one profile and its first launch point as
    the start: the grid and the time base the oracle computes do not depend on either."""
    doc = sc.model_dump(mode="json", exclude_none=True)
    if isinstance(sc.fleet, MixedFleet):
        first = doc["fleet"]["mix"][0]
        doc["fleet"] = {"profile": first["profile"], "available": first["available"]}
    points = doc.pop("launch_points", None)
    if points:
        doc["start"] = {k: v for k, v in points[0].items() if k not in ("name", "max_robots")}
    return doc


def completion_from_counts(counts: list[int], required: int) -> int | None:
    """sum_t d_t: the number of instants with fewer than ``required`` cells explored, or None
    when the target is never reached."""
    for j, count in enumerate(counts):
        if count >= required:
            return j
    return None


def _check_grid(plan: Plan, spec: Spec) -> None:
    g = plan.grid
    want = {
        "cols": spec.grid.cols,
        "rows": spec.grid.rows,
        "free_cells": len(spec.grid.free),
        "required_cells": spec.required_cells,
        "instants": spec.instants,
    }
    got = {k: getattr(g, k) for k in want}
    assert got == want, f"grid summary {got} != recomputed {want}"
    assert _close(g.cell_size_m, spec.grid.cell_size_m), f"grid.cell_size_m {g.cell_size_m}"
    assert _close(g.epoch_s, spec.epoch_s), f"grid.epoch_s {g.epoch_s} != {spec.epoch_s}"
    horizon = (spec.instants - 1) * spec.epoch_s
    assert _close(g.horizon_s, horizon), f"grid.horizon_s {g.horizon_s} != {horizon}"


def _check_path(robot: RobotPlan, spec: Spec, starts: set[Cell]) -> list[Cell]:
    rid = robot.robot_id
    n = spec.instants
    grid = spec.grid
    assert len(robot.path) == n, f"robot {rid}: {len(robot.path)} path points, expected N={n}"
    cells: list[Cell] = []
    for i, point in enumerate(robot.path, start=1):
        cell = (point.col, point.row)
        where = f"robot {rid} instant {i}"
        assert point.instant == i, f"{where}: instant field is {point.instant}"
        assert _close(point.time_s, (i - 1) * spec.epoch_s), f"{where}: time_s {point.time_s}"
        assert grid.is_free(cell), f"{where}: cell {cell} is blocked or outside the area"
        cx, cy = grid.centre(cell)
        assert _close(point.x_m, cx) and _close(point.y_m, cy), (
            f"{where}: ({point.x_m}, {point.y_m}) is not the centre ({cx}, {cy}) of {cell}"
        )
        if cells:
            prev = cells[-1]
            step = (abs(cell[0] - prev[0]), abs(cell[1] - prev[1]))
            allowed = {(0, 0), (0, 1), (1, 0)}
            if grid.connectivity == 8:
                allowed.add((1, 1))
            assert step in allowed, (
                f"{where}: move {prev} -> {cell} is not a stay or a {grid.connectivity}-connected neighbour"
            )
        cells.append(cell)
    assert cells[0] in starts, f"robot {rid}: starts at {cells[0]}, not at a start {sorted(starts)}"
    return cells


def completion_index(paths: Sequence[Sequence[Cell]], required: int) -> int:
    """0-based position of the completion instant t_c: the first instant with ``>= required``
    cells explored by the union of the paths, the last instant when there is none."""
    seen: set[Cell] = set()
    for i, cells in enumerate(zip(*paths, strict=True)):
        seen.update(cells)
        if len(seen) >= required:
            return i
    return len(paths[0]) - 1


def battery_series(
    energies: Sequence[SpecEnergy],
    paths: Sequence[Sequence[Cell]],
    required: int,
    horizon: EnergyHorizon,
) -> list[list[float]]:
    """Each robot's battery at every instant, from its path by eq. 8 under the energy horizon.

    With ``c`` the completion position (:func:`completion_index`), the transition ``i -> i + 1``
    (0-based positions) of robot ``r`` draws the fixed ``(P_RX + P_idle) * epoch_s`` for every
    ``i`` ("trt"), for ``i < c`` ("completion"), for ``i < e_r`` ("last_move", ``e_r`` = 1 + the
    last ``i < c`` at which ``r`` moves, 0 when it never does); motion when ``r`` moves (times
    sqrt(2) diagonally) and sensing when it enters a cell unexplored at ``i``, except after ``c``
    in "completion" (nothing is drawn there).
    """
    n = len(paths[0])
    c = completion_index(paths, required)
    ends: list[int] = []
    for path in paths:
        if horizon == "trt":
            ends.append(n - 1)
        elif horizon == "completion":
            ends.append(c)
        else:
            ends.append(1 + max((i for i in range(c) if path[i + 1] != path[i]), default=-1))
    explored: set[Cell] = {path[0] for path in paths}
    series = [[energy.battery_j] for energy in energies]
    for i in range(n - 1):
        for r, (energy, path) in enumerate(zip(energies, paths, strict=True)):
            src, dst = path[i], path[i + 1]
            drawn = energy.fixed_j if i < ends[r] else 0.0
            if horizon != "completion" or i < c:
                if dst != src:
                    drawn += energy.move_cost(src[0] != dst[0] and src[1] != dst[1])
                if dst not in explored:
                    drawn += energy.sense_j[dst]
            series[r].append(series[r][-1] - drawn)
        explored.update(path[i + 1] for path in paths)
    return series


def _check_mission_end(plan: Plan, spec: Spec, paths: list[list[Cell]]) -> None:
    """With "completion" and "last_move" the mission ends when the target is met: no robot moves
    after the completion instant (the last instant when the target is never met)."""
    if spec.energy_horizon == "trt":
        return
    c = completion_index(paths, spec.required_cells)
    for robot, path in zip(plan.robots, paths, strict=True):
        moved = [i + 1 for i in range(c, len(path)) if path[i] != path[c]]
        assert not moved, (
            f"robot {robot.robot_id}: moves after the completion instant {c + 1} "
            f"(energy_horizon {spec.energy_horizon!r}), at instants {moved}"
        )


def _sensing_paid(paths: list[list[Cell]]) -> list[int]:
    """Per robot, the transitions in which it entered a cell unexplored at the previous instant."""
    explored: set[Cell] = {path[0] for path in paths}
    paid = [0 for _ in paths]
    for i in range(1, len(paths[0])):
        for r, path in enumerate(paths):
            paid[r] += int(path[i] not in explored)
        explored.update(path[i] for path in paths)
    return paid


def _check_batteries(plan: Plan, spec: Spec, paths: list[list[Cell]], setup: FleetSetup) -> None:
    energies = [_energy_of(robot, setup) for robot in plan.robots]
    scale = max(e.battery_j for e in energies)
    mode = spec.energy_horizon
    series = battery_series(energies, paths, spec.required_cells, mode)
    for robot, want, want_paid in zip(plan.robots, series, _sensing_paid(paths), strict=True):
        rid = robot.robot_id
        got = robot.battery_j
        assert len(got) == spec.instants, f"robot {rid}: {len(got)} battery values, N={spec.instants}"
        for i, (g, w) in enumerate(zip(got, want, strict=True), start=1):
            assert _close(g, w, scale), (
                f"robot {rid} instant {i}: battery {g!r} J, energy model gives {w!r} J "
                f"(energy_horizon {mode!r})"
            )
            assert g >= -_NEG_TOL, f"robot {rid} instant {i}: battery {g} J < 0"
        used = got[0] - got[-1]
        assert _close(robot.energy_used_j, used, scale), (
            f"robot {rid}: energy_used_j {robot.energy_used_j} != battery[0] - battery[-1] = {used}"
        )
        assert robot.cells_explored == want_paid, (
            f"robot {rid}: cells_explored {robot.cells_explored}, it paid sensing {want_paid} times"
        )


def _energy_of(robot: RobotPlan, setup: FleetSetup) -> SpecEnergy:
    """The energy model of the robot's profile (the fleet's one profile for plans that name none)."""
    if robot.profile is None:
        return setup.entries[0].kind.energy
    return setup.entries[setup.entry_index(robot.profile)].kind.energy


def _check_fleet(plan: Plan, sc: Scenario, setup: FleetSetup, paths: list[list[Cell]]) -> None:
    """Profiles, composition and launch points against the scenario's fleet and launch points."""
    names = [e.name for e in setup.entries]
    if isinstance(sc.fleet, MixedFleet):
        assert plan.profile is None, "a mixed fleet's plan names no single profile"
        assert [p.name for p in plan.profiles] == names, f"profiles {plan.profiles} != the mix's {names}"
        if plan.robots:
            assert plan.composition is not None, "a mixed fleet's plan without its composition"
            counts = [c.count for c in plan.composition]
            assert counts == [sum(1 for r in plan.robots if r.profile == n) for n in names], (
                f"composition {counts} does not count the robots' profiles"
            )
            cost = sum((n * e.cost for n, e in zip(counts, setup.entries, strict=True)), Fraction(0))
            assert plan.total_cost is not None and _close(plan.total_cost, float(cost)), (
                f"total_cost {plan.total_cost} != {float(cost)}"
            )
            for entry, n in zip(setup.entries, counts, strict=True):
                assert n <= entry.available, f"{n} robots of {entry.name}, {entry.available} available"
    else:
        spec_profile = build_spec(sc).profile
        assert plan.profile == spec_profile, f"profile {plan.profile} is not the scenario's"
    for robot in plan.robots:
        assert robot.profile is None or robot.profile in names, (
            f"robot {robot.robot_id}: profile {robot.profile}"
        )
    for launch in setup.launches:
        starting = sum(1 for path in paths if path[0] == launch.cell)
        if launch.max_robots is not None:
            assert starting <= launch.max_robots, (
                f"{starting} robots start at {launch.cell}, max {launch.max_robots}"
            )
    if sc.launch_points is not None:
        assert plan.launch_points is not None and len(plan.launch_points) == len(setup.launches)
        for point, launch in zip(plan.launch_points, setup.launches, strict=True):
            assert (point.col, point.row) == launch.cell, (
                f"launch point {point.name} at {(point.col, point.row)}"
            )
            assert point.robots == sum(1 for path in paths if path[0] == launch.cell)


def _explored_counts(spec: Spec, paths: list[list[Cell]]) -> list[int]:
    seen: set[Cell] = set()
    counts = []
    for t in range(spec.instants):
        seen.update(path[t] for path in paths)
        counts.append(len(seen))
    return counts


def _check_clock(plan: Plan, sc: Scenario) -> None:
    """With a start_time, every path point and timeline instant is dated start_time + time_s
    (RFC 3339 in UTC, to the microsecond); without one, none is."""
    assert plan.start_time == sc.start_time, f"start_time {plan.start_time} != the scenario's {sc.start_time}"
    points = [(f"robot {r.robot_id} instant {p.instant}", p) for r in plan.robots for p in r.path]
    points += [(f"timeline instant {p.instant}", p) for p in plan.timeline]
    for where, point in points:
        if sc.start_time is None:
            assert point.time is None, f"{where}: time {point.time} without a start_time"
            continue
        assert point.time is not None and point.time.endswith("Z"), f"{where}: time {point.time} is not UTC"
        want = (sc.start_time + timedelta(seconds=point.time_s)).astimezone(UTC)
        assert datetime.fromisoformat(point.time) == want, f"{where}: time {point.time} != {want.isoformat()}"


def check_plan(plan: Plan, scenario: Scenario | Mapping[str, Any]) -> None:
    """Assert every invariant of ``plan`` against its scenario; AssertionError says which."""
    sc = _as_scenario(scenario)
    setup = read_fleet_scenario(sc.model_dump(mode="json", exclude_none=True))
    spec = build_spec(_single_form(sc))
    free = len(spec.grid.free)
    n = spec.instants
    s = spec.grid.cell_size_m
    _check_grid(plan, spec)
    assert plan.scenario_name == sc.name, f"scenario_name {plan.scenario_name!r} != {sc.name!r}"
    tfs = sum(e.available for e in setup.entries)
    assert plan.total_fleet_size == tfs, f"total_fleet_size {plan.total_fleet_size} != the fleet's {tfs}"
    assert _close(plan.exploration_rate, sc.exploration_rate), "exploration_rate differs"
    assert _close(plan.target_response_time_s, sc.target_response_time_s), "TRT differs"
    horizon = getattr(plan, "energy_horizon", "trt")  # getattr: Plan.energy_horizon is landing now
    assert horizon == spec.energy_horizon, f"energy_horizon {horizon!r} != the scenario's"
    _check_clock(plan, sc)

    ids = [r.robot_id for r in plan.robots]
    assert ids == list(range(1, len(ids) + 1)), f"robot ids {ids} are not 1..{len(ids)}"
    starts = {launch.cell for launch in setup.launches}
    paths = [_check_path(robot, spec, starts) for robot in plan.robots]
    _check_fleet(plan, sc, setup, paths)
    if paths:
        _check_mission_end(plan, spec, paths)
        _check_batteries(plan, spec, paths, setup)
        counts = _explored_counts(spec, paths)
        assert len(plan.timeline) == n, f"timeline has {len(plan.timeline)} points, N={n}"
        for i, (point, want) in enumerate(zip(plan.timeline, counts, strict=True), start=1):
            assert point.instant == i, f"timeline point {i}: instant field {point.instant}"
            assert _close(point.time_s, (i - 1) * spec.epoch_s), f"timeline {i}: {point.time_s}"
            assert point.explored_cells == want, (
                f"timeline instant {i}: {point.explored_cells} explored cells, "
                f"union of the paths gives {want}"
            )
            assert _close(point.explored_fraction, want / free), (
                f"timeline instant {i}: fraction {point.explored_fraction} != {want}/{free}"
            )
    if plan.timeline:
        last = plan.timeline[-1].explored_cells
        assert plan.explored_cells == last, (
            f"explored_cells {plan.explored_cells} != last timeline value {last}"
        )
    assert _close(plan.explored_fraction, plan.explored_cells / free), (
        f"explored_fraction {plan.explored_fraction} != {plan.explored_cells}/{free}"
    )
    assert _close(plan.explored_area_m2, plan.explored_cells * s * s), (
        f"explored_area_m2 {plan.explored_area_m2} != {plan.explored_cells} cells x {s * s} m2"
    )

    if plan.feasible:
        assert plan.status in ("optimal", "feasible"), f"feasible plan with status {plan.status}"
        assert plan.fleet_size == len(plan.robots), (
            f"fleet_size {plan.fleet_size} but {len(plan.robots)} robot plans"
        )
        assert plan.fleet_size is not None and 1 <= plan.fleet_size <= tfs
        counts = [p.explored_cells for p in plan.timeline]
        assert counts and counts[-1] >= spec.required_cells, (
            f"feasible plan explores {counts[-1] if counts else None} cells by t_N, K={spec.required_cells}"
        )
        completion = completion_from_counts(counts, spec.required_cells)
        assert completion is not None and plan.completion_epochs == completion, (
            f"completion_epochs {plan.completion_epochs}, timeline gives {completion}"
        )
        assert plan.completion_s is not None and _close(plan.completion_s, completion * spec.epoch_s), (
            f"completion_s {plan.completion_s} != {completion} x {spec.epoch_s}"
        )
        if plan.optimal:
            assert plan.status == "optimal", f"optimal plan with status {plan.status}"
            assert plan.fleet_size_proven_minimal, "optimal but fleet size not proven minimal"
    else:
        assert plan.status in ("infeasible", "unknown"), f"infeasible plan, status {plan.status}"
        assert plan.fleet_size is None, f"infeasible plan with fleet_size {plan.fleet_size}"
        assert plan.completion_epochs is None, "infeasible plan with a completion time"
        assert not plan.optimal, "infeasible plan marked optimal"
        if plan.max_explorable_fraction is not None and paths and not isinstance(sc.fleet, MixedFleet):
            assert len(paths) == tfs, f"max-exploration plan uses {len(paths)} robots, TFS={tfs}"
            assert _close(plan.max_explorable_fraction, plan.explored_cells / free), (
                f"max_explorable_fraction {plan.max_explorable_fraction} but the paths explore "
                f"{plan.explored_cells}/{free}"
            )
        if plan.max_explorable_fraction is not None:
            k_frac = spec.required_cells / free
            assert plan.max_explorable_fraction < k_frac - 1e-12, (
                f"infeasible, yet max_explorable_fraction {plan.max_explorable_fraction} >= K/free = {k_frac}"
            )


def check_trials_monotone(plan: Plan) -> None:
    """Trials follow Algorithm 1: fleet sizes increase; the answer is the first feasible trial;
    a proven-minimal answer has every smaller fleet size proven infeasible."""
    sizes = [t.fleet_size for t in plan.trials]
    assert sizes == sorted(set(sizes)), f"trial fleet sizes {sizes} are not strictly increasing"
    assert all(1 <= s <= plan.total_fleet_size for s in sizes), f"trial sizes {sizes} out of range"
    first_ok = next((t for t in plan.trials if t.outcome in _FEASIBLE_OUTCOMES), None)
    if plan.feasible:
        assert first_ok is not None, "feasible plan but no feasible trial"
        assert first_ok.fleet_size == plan.fleet_size, (
            f"answer fleet size {plan.fleet_size}, first feasible trial is {first_ok.fleet_size}"
        )
        assert first_ok.completion_epochs == plan.completion_epochs, (
            f"trial R={first_ok.fleet_size} completion {first_ok.completion_epochs} "
            f"!= plan {plan.completion_epochs}"
        )
        assert plan.trials[-1] is first_ok, (
            f"Algorithm 1 stops at the first feasible R, yet trials go on to {sizes[-1]}"
        )
        if plan.fleet_size_proven_minimal:
            r = plan.fleet_size
            assert r is not None and sizes == list(range(1, r + 1)), (
                f"fleet size {r} proven minimal but trials cover {sizes}, not 1..{r}"
            )
            before = [(t.fleet_size, t.outcome) for t in plan.trials[:-1]]
            assert all(o in _INFEASIBLE_OUTCOMES for _, o in before), (
                f"fleet size {r} proven minimal but earlier trials are {before}"
            )
            assert plan.fleet_size_lower_bound == r, (
                f"proven minimal R={r} but fleet_size_lower_bound {plan.fleet_size_lower_bound}"
            )
    else:
        assert first_ok is None, f"infeasible plan but trial R={first_ok.fleet_size} is feasible"
        if plan.status == "infeasible":
            tfs = plan.total_fleet_size
            assert sizes == list(range(1, tfs + 1)), (
                f"proven infeasible but trials cover {sizes}, not 1..{tfs}"
            )
            outcomes = [(t.fleet_size, t.outcome) for t in plan.trials]
            assert all(o in _INFEASIBLE_OUTCOMES for _, o in outcomes), (
                f"proven infeasible but trials are {outcomes}"
            )
    for trial in plan.trials:
        fr = trial.explored_fraction_by_instant
        if trial.outcome in _FEASIBLE_OUTCOMES and fr is not None:
            assert len(fr) == plan.grid.instants, (
                f"trial R={trial.fleet_size}: {len(fr)} fractions, N={plan.grid.instants}"
            )
            assert all(a <= b + 1e-12 for a, b in pairwise(fr)), (
                f"trial R={trial.fleet_size}: explored fraction decreases: {fr}"
            )
            free = plan.grid.free_cells
            counts = [round(f * free) for f in fr]
            want = completion_from_counts(counts, plan.grid.required_cells)
            assert want is not None and trial.completion_epochs == want, (
                f"trial R={trial.fleet_size}: completion {trial.completion_epochs}, "
                f"its explored fractions give {want}"
            )


def assert_most_cells(plan: Plan, oracle_most: int, where: str) -> None:
    """An infeasible plan's best effort against the oracle's most cells over every sub-fleet:
    the plan shown explores at most that, the proven bound is at least that, and when the plan
    says its coverage is proven (bound == explored) it is that."""
    assert plan.explored_cells <= oracle_most, where
    assert plan.max_explorable_fraction_upper_bound is not None, where
    bound_cells = round(plan.max_explorable_fraction_upper_bound * plan.grid.free_cells)
    assert bound_cells >= oracle_most, where
    if bound_cells == plan.explored_cells:
        assert plan.explored_cells == oracle_most, where
