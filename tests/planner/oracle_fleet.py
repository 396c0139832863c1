"""An independent exhaustive oracle for mixed fleets, launch points and replanning from a state.

It extends :mod:`tests.planner.oracle` (whose conventions it keeps: the grid, exact decimal counts via
``dec``, the time base, eq. 8 energy, battery tolerance, the fleet search) and shares nothing with the
planner's code: from ``app/planner`` it uses only the scenario validator (on a copy of the document
turned into the single-profile form) and the energy profiles. The three features, as specified:

1. **Mixed fleets.** ``fleet = {"mix": [{"profile", "available", "cost"=1}], "objective"="robots"}``.
   A composition is a tuple of counts ``(n_1..n_m)``, ``0 <= n_i <= available_i``, not all 0; each
   robot draws its own entry's powers and battery (its motion power at the scenario's speed). It is
   feasible when some joint plan of exactly those robots has ``>= K`` cells explored at ``t_N`` with
   every battery ``>= 0`` at every instant. Keys: objective "robots" ``(robots, cost, completion)``,
   "cost" ``(cost, robots, completion)``, the cost ``sum n_i cost_i`` exact (``dec``). The answer is
   the minimum key and every composition reaching it; when none is feasible, the most cells all the
   robots of every entry together explore by ``t_N``. The single form ``{"profile", "available"}``
   is a one-entry mix of cost 1.
2. **Launch points** (instead of ``start``): each robot starts at one point of the plan's choosing,
   at most ``max_robots`` there; the cell of a point follows the start's rule. At ``t_1`` the
   explored cells are the launch cells someone starts at (an unused launch cell is unexplored).
   A ``start`` (or the default start) is one launch point without a limit.
3. **Replanning** from ``{"elapsed_s": E, "robots": [...], "explored_cells": [...],
   "reinforcements": bool}`` and ``deployed`` (profile name -> robots the parent sent). The
   parent's instants are ``t_i = (i - 1) epoch_s``, ``i = 1..N``, ``N = floor(TRT / epoch_s)``: its
   last instant, the horizon ``H = (N - 1) epoch_s``, may be before ``TRT``. A replan does not
   extend the horizon: its instants are ``E + j epoch_s <= H``, ``j = 0, 1, ...``,
   ``N' = floor((H - E) / epoch_s) + 1`` (exact), for ``0 <= E <= H`` (a replan at ``E = 0`` has
   the parent's N instants, at ``E = k epoch_s`` it has ``N - k``); at ``j = 0`` the active
   robots stand at their reported cells with their reported batteries, explored = ``explored_cells``
   + the active robots' cells + the launch cells where added robots start; an active robot that
   cannot pay ``(P_RX + P_idle) epoch_s (N' - 1)`` is treated as lost (its reported cell still counts
   as explored: it was there, active, at ``E``); with reinforcements, ``available - deployed`` robots
   per entry may be added at the launch points (or the start), full battery, ``max_robots`` counting
   added robots only. Target ``K`` (the parent's), completion = instants ``j`` with fewer than ``K``
   explored. Keys on the *added* composition: "robots" ``(added robots, added cost, completion)``,
   "cost" ``(added cost, added robots, completion)``.

When no composition reaches the target, the "most cells" fields are read literally: every robot
together (all of every entry; in a replan every active robot plus, with reinforcements, every unused
one), and 0 when no valid joint plan of all of them exists (a battery that cannot pay the horizon's
fixed draw, as in :func:`tests.planner.oracle.max_explored_cells`, or launch limits that cannot hold
them all). :func:`most_cells_any_subfleet` gives the best over sub-fleets instead.

Search (the existing oracle's, per robot): a breadth-first sweep over instants of states
``(explored set, sorted (kind, cell) of each robot)`` keeping the Pareto-maximal battery vectors per
state; robots of the same kind are interchangeable (their batteries on one cell sorted descending),
robots of different kinds are not. The first layer is every way the launched robots can stand at the
launch points within the limits. The two exact prunings carry over with each robot's own energy: a
robot that cannot pay its fixed draw to ``t_N`` is dropped, and so is a state that cannot reach ``K``
even if every robot explored a new cell on each remaining transition its battery still allows.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from itertools import combinations_with_replacement, groupby, product
from typing import Any, Literal

from app.planner.types.profiles import builtin_profiles
from tests.planner.oracle import Cell, EnergyHorizon, SpecEnergy, SpecGrid, _dominates, build_spec, dec

Objective = Literal["robots", "cost"]
Composition = tuple[int, ...]
Key = tuple[int | Fraction, int | Fraction, int]
"""(robots, cost, completion) for objective "robots", (cost, robots, completion) for "cost"."""


# --- the joint search of robots of several kinds ----------------------------------------------


@dataclass(frozen=True)
class RobotKind:
    """The energy model of one profile in one scenario (eq. 8 terms times ``epoch_s``)."""

    name: str
    energy: SpecEnergy
    eps: float  # battery tolerance (the existing oracle's: 1e-9 * max(1, capacity))

    @property
    def min_explore_j(self) -> float:
        """Least energy an exploring transition costs beyond the fixed draw: it must move (every
        robot's own cell is explored) and sense."""
        return self.energy.move_j + min(self.energy.sense_j.values())


@dataclass(frozen=True)
class Robot:
    """One robot of a joint search: its kind, battery at the first instant, and its cell there
    (``None``: it starts at a launch point of the plan's choosing)."""

    kind: int
    battery_j: float
    cell: Cell | None = None


@dataclass(frozen=True)
class Launch:
    cell: Cell
    max_robots: int | None = None


@dataclass(frozen=True)
class JointProblem:
    """Robots on a grid from the first instant (index 1) to instant ``instants`` (index N)."""

    grid: SpecGrid
    kinds: tuple[RobotKind, ...]
    robots: tuple[Robot, ...]
    launches: tuple[Launch, ...]
    explored: frozenset[Cell]  # explored at the first instant besides the robots' own cells
    instants: int


_State = tuple[int, tuple[tuple[int, int], ...]]  # (explored bitmask, sorted (kind, cell index))
_Bats = tuple[float, ...]


def _insert(front: list[_Bats], bats: _Bats) -> None:
    for other in front:
        if _dominates(other, bats):
            return
    front[:] = [o for o in front if not _dominates(bats, o)]
    front.append(bats)


def _splits(count: int, parts: int) -> Iterator[tuple[int, ...]]:
    """Every way of putting ``count`` identical robots at ``parts`` launch points."""
    if parts == 1:
        yield (count,)
        return
    for first in range(count + 1):
        for rest in _splits(count - first, parts - 1):
            yield (first, *rest)


class JointSearch:
    """Exhaustive search of one :class:`JointProblem`."""

    def __init__(self, problem: JointProblem) -> None:
        self.problem = problem
        self.kinds = problem.kinds
        self.n = problem.instants
        self.cells = list(problem.grid.free)
        self.index = {c: i for i, c in enumerate(self.cells)}
        # options[kind][cell] = [(dst, energy without sensing, sensing energy if dst unexplored)]
        self.options: list[list[list[tuple[int, float, float]]]] = []
        for kind in self.kinds:
            energy = kind.energy
            per_cell: list[list[tuple[int, float, float]]] = []
            for cell in self.cells:
                opts = [(self.index[cell], energy.fixed_j, energy.sense_j[cell])]
                for other, diagonal in problem.grid.neighbours(cell):
                    move = energy.fixed_j + energy.move_cost(diagonal)
                    opts.append((self.index[other], move, energy.sense_j[other]))
                per_cell.append(opts)
            self.options.append(per_cell)
        self._first: dict[_State, list[_Bats]] | None = None

    def _reserve(self, kind: int, instant: int) -> float:
        """Battery a robot of ``kind`` needs at ``instant`` to stay put until t_N."""
        return (self.n - instant) * self.kinds[kind].energy.fixed_j

    def _cap(self, kind: int, bat: float, instant: int, deadline: int) -> int:
        """Most new cells one robot can still explore by ``deadline`` (see the existing oracle)."""
        k = self.kinds[kind]
        spare = bat - self._reserve(kind, instant) + k.eps
        return min(deadline - instant, max(0, math.floor(spare / k.min_explore_j)))

    def first_layer(self) -> dict[_State, list[_Bats]]:
        """Every state at the first instant: the launched robots placed within the limits."""
        if self._first is not None:
            return self._first
        problem = self.problem
        layer: dict[_State, list[_Bats]] = {}
        self._first = layer
        for robot in problem.robots:
            if robot.battery_j < self._reserve(robot.kind, 1) - self.kinds[robot.kind].eps:
                return layer  # this robot cannot pay the horizon's fixed draw: no valid plan
        for cell in problem.explored:
            if cell not in self.index:
                raise ValueError(f"explored cell {cell} is not free")
        fixed: list[tuple[int, int, float]] = []
        groups: dict[tuple[int, float], int] = {}
        for robot in problem.robots:
            if robot.cell is None:
                groups[(robot.kind, robot.battery_j)] = groups.get((robot.kind, robot.battery_j), 0) + 1
            else:
                if robot.cell not in self.index:
                    raise ValueError(f"robot cell {robot.cell} is not free")
                fixed.append((robot.kind, self.index[robot.cell], robot.battery_j))
        launches = problem.launches
        if groups and not launches:
            raise ValueError("robots to launch but no launch point")
        base = 0
        for cell in problem.explored:
            base |= 1 << self.index[cell]
        for _, pos, _ in fixed:
            base |= 1 << pos
        launch_idx = [self.index[lp.cell] for lp in launches]
        group_items = list(groups.items())
        for split in product(*(list(_splits(count, len(launches))) for _, count in group_items)):
            per_point = [sum(s[p] for s in split) for p in range(len(launches))]
            if any(
                lp.max_robots is not None and k > lp.max_robots
                for lp, k in zip(launches, per_point, strict=True)
            ):
                continue
            robots = list(fixed)
            mask = base
            for ((kind, bat), _), s in zip(group_items, split, strict=True):
                for p, k in enumerate(s):
                    robots.extend([(kind, launch_idx[p], bat)] * k)
                    if k:
                        mask |= 1 << launch_idx[p]
            robots.sort(key=lambda r: (r[0], r[1], -r[2]))
            key: _State = (mask, tuple((r[0], r[1]) for r in robots))
            _insert(layer.setdefault(key, []), tuple(r[2] for r in robots))
        return layer

    def _successors(
        self, key: _State, bats: _Bats, instant: int, target: int, deadline: int
    ) -> Iterator[tuple[_State, _Bats]]:
        explored, robots = key
        missing = target - explored.bit_count()
        groups: dict[tuple[int, int, float], int] = {}
        for (kind, pos), bat in zip(robots, bats, strict=True):
            groups[(kind, pos, bat)] = groups.get((kind, pos, bat), 0) + 1
        # Per group: (kind, count, options (dst, battery left, bound on new cells from here)).
        scored: list[tuple[int, int, list[tuple[int, float, int]]]] = []
        for (kind, pos, bat), count in groups.items():
            need = self._reserve(kind, instant + 1) - self.kinds[kind].eps
            opts: list[tuple[int, float, int]] = []
            for dst, move_j, sense_j in self.options[kind][pos]:
                fresh = not explored >> dst & 1
                left = bat - (move_j + sense_j if fresh else move_j)
                if left >= need:
                    opts.append((dst, left, int(fresh) + self._cap(kind, left, instant + 1, deadline)))
            if not opts:
                return
            scored.append((kind, count, opts))
        best = [max(o[2] for o in opts) for _, _, opts in scored]
        total_best = sum(count * b for (_, count, _), b in zip(scored, best, strict=True))
        if total_best < missing:
            return
        per_group: list[list[tuple[tuple[int, int, float], ...]]] = []
        for (kind, count, opts), b in zip(scored, best, strict=True):
            floor_u = missing - (total_best - b)
            kept = [(kind, o[0], o[1]) for o in opts if o[2] >= floor_u]
            per_group.append(list(combinations_with_replacement(kept, count)))
        for combo in product(*per_group):
            moved = sorted((r for group in combo for r in group), key=lambda r: (r[0], r[1], -r[2]))
            new_explored = explored
            for r in moved:
                new_explored |= 1 << r[1]
            yield (new_explored, tuple((r[0], r[1]) for r in moved)), tuple(r[2] for r in moved)

    def _bound(self, key: _State, bats: _Bats, instant: int, deadline: int) -> int:
        return key[0].bit_count() + sum(
            self._cap(kind, b, instant, deadline) for (kind, _), b in zip(key[1], bats, strict=True)
        )

    def reaches_by(self, target: int, deadline: int) -> bool:
        """Whether some joint plan, battery feasible until t_N, has ``target`` cells explored at
        instant ``deadline`` (1-based)."""
        level: dict[_State, list[_Bats]] = {}
        for key, fronts in self.first_layer().items():
            if key[0].bit_count() >= target:
                return True
            for bats in fronts:
                if self._bound(key, bats, 1, deadline) >= target:
                    _insert(level.setdefault(key, []), bats)
        for instant in range(1, deadline):
            nxt: dict[_State, list[_Bats]] = {}
            for key, fronts in level.items():
                for bats in fronts:
                    for new_key, new_bats in self._successors(key, bats, instant, target, deadline):
                        if new_key[0].bit_count() >= target:
                            return True
                        if self._bound(new_key, new_bats, instant + 1, deadline) >= target:
                            _insert(nxt.setdefault(new_key, []), new_bats)
            if not nxt:
                return False
            level = nxt
        return False

    def first_instant_reaching(self, target: int) -> int | None:
        """Smallest instant (1-based) at which ``target`` cells can be explored, None if none."""
        for deadline in range(1, self.n + 1):
            if self.reaches_by(target, deadline):
                return deadline
        return None

    def max_explored(self) -> int:
        """Most cells explored at t_N, battery feasible throughout (0 when no valid plan exists)."""
        for target in range(len(self.cells), 0, -1):
            if self.reaches_by(target, self.n):
                return target
        return 0


# --- reading the scenario ---------------------------------------------------------------------


@dataclass(frozen=True)
class Entry:
    """One entry of the (mixed) fleet."""

    name: str  # the profile's name (built-in name or the inline profile's "name")
    kind: RobotKind
    available: int
    cost: Fraction


@dataclass(frozen=True)
class FleetSetup:
    """What the oracle reads from a scenario with the new fields."""

    grid: SpecGrid
    entries: tuple[Entry, ...]
    objective: Objective
    launches: tuple[Launch, ...]  # the start (one point, no limit) when there are no launch points
    instants: int  # N
    required_cells: int  # K
    epoch_exact: Fraction
    target_response_time_s: Fraction
    energy_horizon: EnergyHorizon = "trt"

    @property
    def kinds(self) -> tuple[RobotKind, ...]:
        return tuple(e.kind for e in self.entries)

    def entry_index(self, name: str) -> int:
        for i, entry in enumerate(self.entries):
            if entry.name == name:
                return i
        raise ValueError(f"profile {name!r} is not an entry of the fleet")

    def primary(self, counts: Composition) -> tuple[int | Fraction, int | Fraction]:
        """The first two components of the key of ``counts`` in the objective's order."""
        robots = sum(counts)
        cost = sum((n * e.cost for n, e in zip(counts, self.entries, strict=True)), Fraction(0))
        return (robots, cost) if self.objective == "robots" else (cost, robots)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where}: a finite number is required, got {value!r}")
    return value


def _count(value: Any, where: str, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise ValueError(f"{where}: an integer >= {least} is required, got {value!r}")
    return value


def _fleet_entries(fleet: Any) -> tuple[list[tuple[Any, int, Fraction]], Objective]:
    """(profile, available, cost) of each entry, and the objective."""
    if not isinstance(fleet, Mapping):
        raise ValueError("fleet: an object is required")
    if "mix" not in fleet:
        return [(fleet.get("profile"), _count(fleet.get("available"), "fleet.available", 1), Fraction(1))], (
            "robots"
        )
    if set(fleet) - {"mix", "objective"}:
        raise ValueError(f"fleet: unknown fields {sorted(set(fleet) - {'mix', 'objective'})}")
    objective = fleet.get("objective", "robots")
    if objective not in ("robots", "cost"):
        raise ValueError(f"fleet.objective: 'robots' or 'cost', got {objective!r}")
    mix = fleet["mix"]
    if not isinstance(mix, list) or not mix:
        raise ValueError("fleet.mix: a non-empty list is required")
    out: list[tuple[Any, int, Fraction]] = []
    for i, item in enumerate(mix):
        if not isinstance(item, Mapping) or set(item) - {"profile", "available", "cost"}:
            raise ValueError(f"fleet.mix[{i}]: an object with profile, available and cost is required")
        available = _count(item.get("available"), f"fleet.mix[{i}].available", 1)
        cost = dec(_number(item.get("cost", 1), f"fleet.mix[{i}].cost"))
        if cost <= 0:
            raise ValueError(f"fleet.mix[{i}].cost: must be > 0")
        out.append((item.get("profile"), available, cost))
    return out, "cost" if objective == "cost" else "robots"


def _point_cell(point: Any, where: str, cell_size: Fraction) -> Cell:
    if not isinstance(point, Mapping):
        raise ValueError(f"{where}: an object is required")
    if point.get("x_m") is None or point.get("y_m") is None:
        raise NotImplementedError("the oracle handles local (x_m, y_m) positions only")
    x = dec(_number(point["x_m"], f"{where}.x_m"))
    y = dec(_number(point["y_m"], f"{where}.y_m"))
    return (math.floor(x / cell_size), math.floor(y / cell_size))


def read_fleet_scenario(doc: Mapping[str, Any]) -> FleetSetup:
    """Read a scenario with ``fleet.mix`` and/or ``launch_points``. The rest of the document is
    validated by the existing oracle (``parse_scenario`` on a single-profile copy without launch
    points, one per entry, which also gives each entry's energy terms)."""
    launch_points = doc.get("launch_points")
    if launch_points is not None and doc.get("start") is not None:
        raise ValueError("give either start or launch_points, not both")
    raw_entries, objective = _fleet_entries(doc.get("fleet"))
    entries: list[Entry] = []
    specs = []
    for profile, available, cost in raw_entries:
        if isinstance(profile, str) and profile not in builtin_profiles():
            raise ValueError(f"unknown profile {profile!r}")
        single = copy.deepcopy(dict(doc))
        single.pop("launch_points", None)
        single["fleet"] = {"profile": profile, "available": available}
        spec = build_spec(single)
        specs.append(spec)
        kind = RobotKind(name=spec.profile.name, energy=spec.energy, eps=spec.battery_eps)
        entries.append(Entry(name=spec.profile.name, kind=kind, available=available, cost=cost))
    names = [e.name for e in entries]
    if len(set(names)) != len(names):
        raise ValueError(f"fleet.mix: a profile is given twice ({names})")
    spec = specs[0]
    grid = spec.grid
    launches: list[Launch] = []
    if launch_points is None:
        launches.append(Launch(grid.start))
    else:
        if not isinstance(launch_points, list) or not launch_points:
            raise ValueError("launch_points: a non-empty list is required")
        s = dec(grid.cell_size_m)
        for i, point in enumerate(launch_points):
            where = f"launch_points[{i}]"
            cell = _point_cell(point, where, s)
            if not grid.is_free(cell):
                raise ValueError(f"{where}: cell {cell} is not free")
            limit = point.get("max_robots")
            launches.append(Launch(cell, None if limit is None else _count(limit, f"{where}.max_robots", 1)))
    return FleetSetup(
        grid=grid,
        entries=tuple(entries),
        objective=objective,
        launches=tuple(launches),
        instants=spec.instants,
        required_cells=spec.required_cells,
        epoch_exact=spec.epoch_exact,
        target_response_time_s=dec(_number(doc["target_response_time_s"], "target_response_time_s")),
        energy_horizon=spec.energy_horizon,
    )


def _charged_to_t_n(setup: FleetSetup) -> None:
    """The joint search charges every transition to t_N: the "trt" energy horizon only (the other
    horizons are in :mod:`tests.planner.oracle`, for one profile and one start)."""
    if setup.energy_horizon != "trt":
        mode = setup.energy_horizon
        raise NotImplementedError(f"the fleet oracle handles energy_horizon 'trt' only, not {mode!r}")


def _launched(setup: FleetSetup, counts: Composition) -> list[Robot]:
    """Robots of ``counts`` per entry, full battery, at launch points of the plan's choosing."""
    return [
        Robot(kind=i, battery_j=e.kind.energy.battery_j)
        for i, (n, e) in enumerate(zip(counts, setup.entries, strict=True))
        for _ in range(n)
    ]


# --- 1 and 2: the fleet search ----------------------------------------------------------------


@dataclass(frozen=True)
class FleetAnswer:
    key: Key | None
    """The minimum key over feasible compositions (None when none is feasible)."""
    compositions: frozenset[Composition]
    """Every feasible composition with that key (empty when none)."""
    completion_epochs: int | None
    fleet_size: int | None
    """Robots of the answer's compositions (they share it: it is part of the key)."""
    cost: Fraction | None
    max_explored_cells_with_all: int | None
    """When infeasible: most cells all robots of every entry explore together by t_N."""
    free_cells: int
    required_cells: int
    instants: int


def fleet_problem(setup: FleetSetup, counts: Composition) -> JointProblem:
    _charged_to_t_n(setup)
    return JointProblem(
        grid=setup.grid,
        kinds=setup.kinds,
        robots=tuple(_launched(setup, counts)),
        launches=setup.launches,
        explored=frozenset(),
        instants=setup.instants,
    )


def solve_fleet(scenario_doc: Mapping[str, Any]) -> FleetAnswer:
    """The minimal composition of a (mixed or single) fleet, from a start or launch points."""
    setup = read_fleet_scenario(scenario_doc)
    target = setup.required_cells
    ranges = [range(e.available + 1) for e in setup.entries]
    comps = sorted((c for c in product(*ranges) if any(c)), key=setup.primary)
    for primary, group in groupby(comps, key=setup.primary):
        found: dict[Composition, int] = {}
        for counts in group:
            instant = JointSearch(fleet_problem(setup, counts)).first_instant_reaching(target)
            if instant is not None:
                found[counts] = instant - 1
        if found:
            completion = min(found.values())
            robots, cost = primary if setup.objective == "robots" else primary[::-1]
            assert isinstance(robots, int) and isinstance(cost, Fraction)
            return FleetAnswer(
                key=(*primary, completion),
                compositions=frozenset(c for c, v in found.items() if v == completion),
                completion_epochs=completion,
                fleet_size=robots,
                cost=cost,
                max_explored_cells_with_all=None,
                free_cells=len(setup.grid.free),
                required_cells=target,
                instants=setup.instants,
            )
    everyone = tuple(e.available for e in setup.entries)
    return FleetAnswer(
        key=None,
        compositions=frozenset(),
        completion_epochs=None,
        fleet_size=None,
        cost=None,
        max_explored_cells_with_all=JointSearch(fleet_problem(setup, everyone)).max_explored(),
        free_cells=len(setup.grid.free),
        required_cells=target,
        instants=setup.instants,
    )


def most_cells_any_subfleet(scenario_doc: Mapping[str, Any]) -> int:
    """The other reading of the infeasible answer: the most cells any composition explores by t_N."""
    setup = read_fleet_scenario(scenario_doc)
    ranges = [range(e.available + 1) for e in setup.entries]
    return max(JointSearch(fleet_problem(setup, c)).max_explored() for c in product(*ranges) if any(c))


# --- 3: replanning from a state ---------------------------------------------------------------


@dataclass(frozen=True)
class ReplanAnswer:
    key: Key | None
    """The minimum key over added compositions reaching K (None when none does)."""
    added: frozenset[Composition]
    """Every added composition (counts per fleet entry) with that key."""
    completion_epochs: int | None
    max_explored_cells: int | None
    """When the target is out of reach: most cells by the last instant with every active robot and
    (with reinforcements) every unused robot."""
    instants: int
    """N' = floor((H - E) / epoch_s) + 1, H = (N - 1) epoch_s the parent's last instant."""
    treated_as_lost: frozenset[int]
    """robot_id of the active robots whose battery cannot pay the fixed draw to the last instant."""
    unused: Composition
    """available - deployed per entry (what reinforcements may add)."""


@dataclass(frozen=True)
class ReplanSetup:
    fleet: FleetSetup
    instants: int
    active: tuple[Robot, ...]
    explored: frozenset[Cell]
    unused: Composition  # all 0 without reinforcements
    treated_as_lost: frozenset[int]
    all_unused: Composition


def read_replan(
    scenario_doc: Mapping[str, Any], state_doc: Mapping[str, Any], deployed: Mapping[str, int]
) -> ReplanSetup:
    setup = read_fleet_scenario(scenario_doc)
    grid = setup.grid
    raw_elapsed = _number(state_doc["elapsed_s"], "elapsed_s")
    elapsed = dec(raw_elapsed)
    if elapsed < 0:
        raise ValueError("elapsed_s: must be >= 0")
    # The replan keeps the parent's horizon H = (N - 1) epoch_s, its last instant (not TRT).
    horizon = (setup.instants - 1) * setup.epoch_exact
    if elapsed > horizon:
        raise ValueError(
            f"elapsed_s {raw_elapsed!r} is after the last instant of the plan ({float(horizon)!r} s)"
        )
    instants = math.floor((horizon - elapsed) / setup.epoch_exact) + 1
    s = dec(grid.cell_size_m)
    active: list[Robot] = []
    lost: set[int] = set()
    explored: set[Cell] = set()
    for i, raw in enumerate(state_doc.get("robots", [])):
        where = f"robots[{i}]"
        kind = setup.entry_index(raw["profile"])
        status = raw.get("status")
        if status == "lost":
            continue
        if status != "active":
            raise ValueError(f"{where}.status: 'active' or 'lost', got {status!r}")
        cell = _point_cell(raw, where, s)
        if not grid.is_free(cell):
            raise ValueError(f"{where}: cell {cell} is not free")
        battery = _number(raw["battery_j"], f"{where}.battery_j")
        explored.add(cell)
        energy = setup.entries[kind].kind
        if battery < (instants - 1) * energy.energy.fixed_j - energy.eps:
            lost.add(raw["robot_id"])
            continue
        active.append(Robot(kind=kind, battery_j=battery, cell=cell))
    for item in state_doc.get("explored_cells", []):
        cell = (int(item[0]), int(item[1]))
        if not grid.is_free(cell):
            raise ValueError(f"explored_cells: {cell} is not free")
        explored.add(cell)
    for name in deployed:
        setup.entry_index(name)
    unused = tuple(e.available - deployed.get(e.name, 0) for e in setup.entries)
    if min(unused) < 0:
        raise ValueError(f"deployed {dict(deployed)} exceeds the fleet")
    reinforcements = state_doc.get("reinforcements")
    if not isinstance(reinforcements, bool):
        raise ValueError("reinforcements: true or false is required")
    return ReplanSetup(
        fleet=setup,
        instants=instants,
        active=tuple(active),
        explored=frozenset(explored),
        unused=unused if reinforcements else (0,) * len(unused),
        treated_as_lost=frozenset(lost),
        all_unused=unused,
    )


def replan_problem(rs: ReplanSetup, added: Composition) -> JointProblem:
    _charged_to_t_n(rs.fleet)
    return JointProblem(
        grid=rs.fleet.grid,
        kinds=rs.fleet.kinds,
        robots=rs.active + tuple(_launched(rs.fleet, added)),
        launches=rs.fleet.launches,
        explored=rs.explored,
        instants=rs.instants,
    )


def solve_replan(
    scenario_doc: Mapping[str, Any], state_doc: Mapping[str, Any], deployed: Mapping[str, int]
) -> ReplanAnswer:
    """The fewest robots to add (in the objective's order) so that K cells are explored by the
    replan's last instant, and the completion it then has."""
    rs = read_replan(scenario_doc, state_doc, deployed)
    setup = rs.fleet
    target = setup.required_cells
    comps = sorted(product(*(range(u + 1) for u in rs.unused)), key=setup.primary)
    for primary, group in groupby(comps, key=setup.primary):
        found: dict[Composition, int] = {}
        for added in group:
            instant = JointSearch(replan_problem(rs, added)).first_instant_reaching(target)
            if instant is not None:
                found[added] = instant - 1
        if found:
            completion = min(found.values())
            return ReplanAnswer(
                key=(*primary, completion),
                added=frozenset(c for c, v in found.items() if v == completion),
                completion_epochs=completion,
                max_explored_cells=None,
                instants=rs.instants,
                treated_as_lost=rs.treated_as_lost,
                unused=rs.all_unused,
            )
    return ReplanAnswer(
        key=None,
        added=frozenset(),
        completion_epochs=None,
        max_explored_cells=JointSearch(replan_problem(rs, rs.unused)).max_explored(),
        instants=rs.instants,
        treated_as_lost=rs.treated_as_lost,
        unused=rs.all_unused,
    )


def replan_most_cells_any_subfleet(
    scenario_doc: Mapping[str, Any], state_doc: Mapping[str, Any], deployed: Mapping[str, int]
) -> int:
    """The other reading of the unreachable answer: the best over every added composition."""
    rs = read_replan(scenario_doc, state_doc, deployed)
    return max(
        JointSearch(replan_problem(rs, c)).max_explored() for c in product(*(range(u + 1) for u in rs.unused))
    )


__all__: Sequence[str] = (
    "Entry",
    "FleetAnswer",
    "FleetSetup",
    "JointProblem",
    "JointSearch",
    "Launch",
    "ReplanAnswer",
    "ReplanSetup",
    "Robot",
    "RobotKind",
    "fleet_problem",
    "most_cells_any_subfleet",
    "read_fleet_scenario",
    "read_replan",
    "replan_most_cells_any_subfleet",
    "replan_problem",
    "solve_fleet",
    "solve_replan",
)
