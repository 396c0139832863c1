"""An independent exhaustive oracle for the Mission Planner, written from the specification only.

It shares nothing with ``app/planner``'s grid, energy, model or search code: it re-derives the grid,
the horizon, the target and the energy model from issue 2 (sections 1-3) and the paper's
eqs. 1-9, then searches every joint robot path of a tiny instance.

Conventions (the specification's, restated):

- Numbers are read as written: each float of the scenario is the decimal its ``repr`` prints
  (1.5 is 3/2, 0.1 is 1/10), and every count below is computed from those decimals in exact
  rational arithmetic (:class:`fractions.Fraction`), never from a rounded float quotient.
- Cells: ``col = floor(x / s)``, ``row = floor(y / s)``, ``cols = ceil(width / s)``,
  ``rows = ceil(height / s)``. A cell is free when its centre ``((col + 1/2) s, (row + 1/2) s)``
  lies inside the closed area and outside every closed obstacle rectangle (exactly: an edge through
  a centre covers it), and it is not in ``blocked_cells``. The start cell holds the start point;
  by default it is the free cell with the lowest ``(row, col)``.
- Moves: stay, or go to one of the 8 (or 4) neighbouring free cells. Diagonal moves beside blocked
  cells are allowed (eq. 3 has no corner-cutting rule).
- Time: ``epoch_s`` defaults to ``cell_size_m / speed_mps`` (exactly: 100 m at 1.5 m/s is
  200/3 s); ``N = floor(TRT / epoch_s)`` instants, exactly (600 s of 200/3 s epochs is 9, where
  the float quotient 600 / 66.66666666666667 floors to 8); at ``t_1`` every robot is at the start
  cell, which is explored. ``K = ceil(ERR * free_cells)`` cells must be explored by ``t_N``
  (eq. 1), exactly (0.7 of 10 cells is 7). Completion is the number of instants at which fewer
  than ``K`` cells are explored (sum of ``d_t``, eqs. 7 and 9).
- Energy per robot and transition ``t -> t+1`` from ``c`` to ``c'`` (eq. 8, powers times
  ``epoch_s``, the float nearest the exact epoch; float sums, so batteries are compared with a
  relative tolerance): always ``(P_RX + P_idle) * epoch_s``; when ``c' != c`` also
  ``P_motion(speed) * epoch_s``, times ``sqrt(2)`` for a diagonal move; when ``c'`` was not explored
  at ``t`` also ``(P_SEN + P_TX(c')) * epoch_s`` (two robots entering the same unexplored cell in the
  same transition both pay). The battery starts full and stays ``>= 0`` at every instant.
- Energy horizon (the scenario's ``energy_horizon``, default ``"trt"``): which transitions are
  charged. Let ``t_c`` be the completion instant, the first instant with ``>= K`` cells explored
  (``t_N`` when there is none), so that completion is ``c - 1`` epochs.

  - ``"trt"`` (eq. 8 as the paper writes it): every robot pays every transition ``t_1 -> t_N``.
  - ``"completion"``: the robots are recalled once the target is met. Transitions ``t_i -> t_{i+1}``
    with ``i < c`` are charged in full; after ``t_c`` the paths and the batteries are constant.
  - ``"last_move"``: each robot powers down after its own last move. The paths are constant after
    ``t_c``; robot ``r``'s end ``t_{e_r}`` is the instant after its last move (``e_r = 1`` when it
    never moves). It pays the fixed draw on the transitions ``t_i -> t_{i+1}`` with ``i < e_r`` and
    motion and sensing on its moves, nothing after ``t_{e_r}``.

  The modes are nested: a ``"trt"`` plan stopped at ``t_c`` is a ``"completion"`` plan, and a
  ``"completion"`` plan is a ``"last_move"`` plan, each charged at most as much as before.
- Fleet search (Algorithm 1): the smallest ``R`` in ``1..TFS`` with a feasible plan (``>= K`` cells
  at some instant, under the mode's charging), then the smallest completion at that ``R``; if none,
  the most cells all ``TFS`` robots can explore by ``t_N`` under the mode's charging, the target
  never being met (so ``"completion"`` gives ``"trt"``'s figure, and ``"last_move"`` lets robots
  power down early).

Search: a breadth-first sweep over instants of states ``(explored set, multiset of robot cells)``
keeping, per state, only the Pareto-maximal battery vectors. Robots are identical, so robot order is
irrelevant (a multiset; batteries of robots on the same cell are sorted). Two exact prunings:
a state whose battery cannot pay the fixed draw ``(P_RX + P_idle) * epoch_s`` of the remaining
charged transitions (the cheapest possible transition is to stay) is dropped, and so is a state that
cannot reach ``K`` cells even if every robot explored a new cell on every remaining transition its
battery still allows. Per mode, for "``K`` cells by ``t_D``" (:meth:`_Search.reaches_by`):

- ``"trt"``: the fixed draw is reserved to ``t_N``.
- ``"completion"``: a plan with ``K`` cells at ``t_D`` and charged to ``t_D`` is a ``"trt"`` plan on
  the horizon ``t_1..t_D``, so the fixed draw is reserved to ``t_D``. Such a plan stopped at its
  completion instant ``t_c <= t_D`` is a ``"completion"`` plan (less is charged), and a
  ``"completion"`` plan with ``t_c = t_D`` is such a plan; so the first ``D`` that succeeds, trying
  ``D = 1, 2, ...``, is the minimal completion instant.
- ``"last_move"``: at each transition an active robot may power down instead of moving or staying;
  from then on it stays and draws nothing. A plan's robots powering down at their ends ``t_{e_r}``
  is such a search path; conversely a robot of a search path that powers down at ``t_p`` moves only
  before ``t_p``, so ``e_r <= p`` and the specification charges it at most as the search did. The
  reserve is 0 (powering down is always possible), and each new cell costs at least the fixed draw
  too, since the robot entering it is active. A powered-down robot's cell is already explored and
  its battery and cell never matter again, so it leaves the state: the state keeps the active
  robots only (that is its active flag), and the Pareto fronts compare the active robots' batteries.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from itertools import combinations_with_replacement, pairwise, product
from typing import Any, Literal, get_args

from app.planner.types.profiles import EnergyProfile, builtin_profiles
from app.planner.types.scenario import RectangleArea, RectangleObstacle, Scenario, parse_scenario

Cell = tuple[int, int]  # (col, row)

EnergyHorizon = Literal["trt", "completion", "last_move"]
ENERGY_HORIZONS: tuple[EnergyHorizon, ...] = get_args(EnergyHorizon)

# Floating tolerance of the energy model only (the counts are exact, see ``dec``): sums of float
# energies are not exact, so a battery within 1e-9 * capacity below zero counts as zero.
_BATTERY_REL_EPS = 1e-9


def dec(value: float) -> Fraction:
    """The decimal ``value`` is written as (its shortest ``repr``), as an exact fraction: 0.1 is
    1/10, not the binary float 3602879701896397 / 2**55."""
    return Fraction(repr(value))


@dataclass(frozen=True)
class SpecGrid:
    """The rasterised rectangle area (section 1 of the specification)."""

    cols: int
    rows: int
    cell_size_m: float
    free: tuple[Cell, ...]  # sorted by (row, col)
    start: Cell
    connectivity: int

    def is_free(self, cell: Cell) -> bool:
        return cell in self._free_set

    @cached_property
    def _free_set(self) -> frozenset[Cell]:
        return frozenset(self.free)

    def centre(self, cell: Cell) -> tuple[float, float]:
        col, row = cell
        s, half = dec(self.cell_size_m), Fraction(1, 2)
        return (float((col + half) * s), float((row + half) * s))

    def neighbours(self, cell: Cell) -> list[tuple[Cell, bool]]:
        """Free cells one move away (not the cell itself), with ``True`` for a diagonal move."""
        free = self._free_set
        col, row = cell
        out: list[tuple[Cell, bool]] = []
        for dc in (-1, 0, 1):
            for dr in (-1, 0, 1):
                if dc == 0 and dr == 0:
                    continue
                diagonal = dc != 0 and dr != 0
                if diagonal and self.connectivity == 4:
                    continue
                other = (col + dc, row + dr)
                if other in free:
                    out.append((other, diagonal))
        return out


@dataclass(frozen=True)
class SpecEnergy:
    """The per-transition energy terms of eq. 8, already multiplied by ``epoch_s`` [J]."""

    battery_j: float
    fixed_j: float  # (P_RX + P_idle) * epoch_s, every transition
    move_j: float  # P_motion(speed) * epoch_s, a straight move
    sense_j: Mapping[Cell, float]  # (P_SEN + P_TX(c')) * epoch_s, entering unexplored c'

    def move_cost(self, diagonal: bool) -> float:
        return self.move_j * math.sqrt(2.0) if diagonal else self.move_j

    def transition_j(self, src: Cell, dst: Cell, dst_was_explored: bool) -> float:
        """Energy of one robot's transition ``src -> dst``; ``dst_was_explored`` is ``e_{t,dst}``."""
        energy = self.fixed_j
        if dst != src:
            diagonal = src[0] != dst[0] and src[1] != dst[1]
            energy += self.move_cost(diagonal)
        if not dst_was_explored:
            energy += self.sense_j[dst]
        return energy


@dataclass(frozen=True)
class Spec:
    """Everything the oracle and the invariant checks derive from a scenario."""

    grid: SpecGrid
    epoch_s: float
    instants: int  # N
    required_cells: int  # K
    energy: SpecEnergy
    profile: EnergyProfile
    total_fleet_size: int
    epoch_exact: Fraction  # epoch_s as an exact fraction (epoch_s is its nearest float)
    energy_horizon: EnergyHorizon = "trt"  # which transitions are charged (module docstring)

    @property
    def battery_eps(self) -> float:
        return _BATTERY_REL_EPS * max(1.0, self.energy.battery_j)


@dataclass(frozen=True)
class OracleAnswer:
    fleet_size: int | None
    """Smallest R in 1..TFS with a feasible plan (None if none)."""
    completion_epochs: int | None
    """Smallest completion (epochs) at that R (None if infeasible)."""
    max_explored_cells_with_all: int | None
    """When infeasible: most cells TFS robots can explore by t_N (None when feasible)."""
    required_cells: int
    free_cells: int
    instants: int


def motion_power_w(points: Iterable[tuple[float, float]], speed_mps: float) -> float:
    """Piecewise linear through (0, 0) and the measured points, extrapolated along the last segment."""
    pts = [(0.0, 0.0), *sorted((float(s), float(p)) for s, p in points)]
    for (s0, p0), (s1, p1) in pairwise(pts):
        if speed_mps <= s1:
            return p0 + (p1 - p0) * (speed_mps - s0) / (s1 - s0)
    (s0, p0), (s1, p1) = pts[-2], pts[-1]
    return p1 + (p1 - p0) * (speed_mps - s1) / (s1 - s0)


def _as_scenario(scenario: Scenario | Mapping[str, Any]) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else parse_scenario(dict(scenario))


def resolve_profile(scenario: Scenario) -> EnergyProfile:
    profile = scenario.fleet.profile
    if isinstance(profile, EnergyProfile):
        return profile
    return builtin_profiles()[profile]


def read_energy_horizon(scenario: Scenario) -> EnergyHorizon:
    """The scenario's ``energy_horizon`` ("trt" when the field is absent or unset)."""
    value = getattr(scenario, "energy_horizon", None)
    if value is None:
        return "trt"
    for mode in ENERGY_HORIZONS:
        if value == mode:
            return mode
    raise ValueError(f"energy_horizon: one of {ENERGY_HORIZONS}, got {value!r}")


def build_grid(scenario: Scenario) -> SpecGrid:
    area = scenario.area
    if not isinstance(area, RectangleArea):
        raise NotImplementedError("the oracle handles rectangle areas only")
    s = dec(scenario.cell_size_m)
    width, height = dec(area.width_m), dec(area.height_m)
    cols = math.ceil(width / s)
    rows = math.ceil(height / s)
    boxes: list[tuple[Fraction, Fraction, Fraction, Fraction]] = []
    for ob in scenario.obstacles:
        if not isinstance(ob, RectangleObstacle):
            raise NotImplementedError("the oracle handles rectangle obstacles only")
        x0, y0 = dec(ob.x_m), dec(ob.y_m)
        boxes.append((x0, y0, x0 + dec(ob.width_m), y0 + dec(ob.height_m)))
    blocked = {(int(c), int(r)) for c, r in scenario.blocked_cells}
    half = Fraction(1, 2)
    free: list[Cell] = []
    for row in range(rows):
        for col in range(cols):
            cx, cy = (col + half) * s, (row + half) * s  # exact centres, closed sets
            if not (0 <= cx <= width and 0 <= cy <= height):
                continue
            in_obstacle = any(x0 <= cx <= x1 and y0 <= cy <= y1 for x0, y0, x1, y1 in boxes)
            if in_obstacle or (col, row) in blocked:
                continue
            free.append((col, row))
    if not free:
        raise ValueError("no free cell")
    if scenario.start is None:
        start = free[0]  # built row by row: lowest (row, col)
    else:
        if scenario.start.x_m is None or scenario.start.y_m is None:
            raise NotImplementedError("the oracle handles local start points only")
        start = (math.floor(dec(scenario.start.x_m) / s), math.floor(dec(scenario.start.y_m) / s))
        if start not in free:
            raise ValueError(f"start cell {start} is not free")
    return SpecGrid(
        cols=cols,
        rows=rows,
        cell_size_m=scenario.cell_size_m,
        free=tuple(free),
        start=start,
        connectivity=scenario.connectivity,
    )


def build_spec(scenario_in: Scenario | Mapping[str, Any]) -> Spec:
    scenario = _as_scenario(scenario_in)
    grid = build_grid(scenario)
    profile = resolve_profile(scenario)
    if scenario.epoch_s is not None:
        epoch_exact = dec(scenario.epoch_s)
    else:
        epoch_exact = dec(scenario.cell_size_m) / dec(scenario.speed_mps)
    instants = math.floor(dec(scenario.target_response_time_s) / epoch_exact)
    required = math.ceil(dec(scenario.exploration_rate) * len(grid.free))
    epoch = float(epoch_exact)  # for the energies and instant times (float tolerances apply)
    sense: dict[Cell, float] = {}
    bs = scenario.base_station
    for cell in grid.free:
        tx = profile.tx_w
        if bs is not None:
            if bs.x_m is None or bs.y_m is None:
                raise NotImplementedError("the oracle handles local base stations only")
            cx, cy = grid.centre(cell)
            d = math.hypot(cx - bs.x_m, cy - bs.y_m)
            d0 = bs.reference_distance_m
            tx = profile.tx_w * (max(d, d0) / d0) ** bs.path_loss_exponent
        sense[cell] = (profile.sensing_w + tx) * epoch
    energy = SpecEnergy(
        battery_j=profile.battery_j,
        fixed_j=(profile.rx_w + profile.idle_w) * epoch,
        move_j=motion_power_w(profile.motion_w_at_mps, scenario.speed_mps) * epoch,
        sense_j=sense,
    )
    return Spec(
        grid=grid,
        epoch_s=epoch,
        instants=instants,
        required_cells=required,
        energy=energy,
        profile=profile,
        total_fleet_size=scenario.fleet.available,
        epoch_exact=epoch_exact,
        energy_horizon=read_energy_horizon(scenario),
    )


# --- the exhaustive search --------------------------------------------------------------------

# A state's key: (explored bitmask, cell indices of the robots still drawing power, sorted). Its
# value: the Pareto-maximal battery vectors, each aligned with the sorted cells and descending among
# robots on the same cell. Only "last_move" ever drops a robot from the key (it powered down).
_Key = tuple[int, tuple[int, ...]]
_Bats = tuple[float, ...]
# One robot's choice for one transition: (destination index or _OFF, battery left, upper bound on
# the new cells it adds from here on, this transition's included).
_Option = tuple[int, float, int]
_OFF = -1  # "last_move": the robot powers down (it stays where it is and draws nothing from now on)


def _dominates(a: _Bats, b: _Bats) -> bool:
    return all(x >= y for x, y in zip(a, b, strict=True))


def _insert(front: list[_Bats], bats: _Bats) -> None:
    for other in front:
        if _dominates(other, bats):
            return
    front[:] = [o for o in front if not _dominates(bats, o)]
    front.append(bats)


class _Search:
    def __init__(self, spec: Spec, robots: int) -> None:
        self.spec = spec
        self.robots = robots
        self.mode = spec.energy_horizon
        grid = spec.grid
        self.cells = list(grid.free)
        self.index = {c: i for i, c in enumerate(self.cells)}
        energy = spec.energy
        # options[i] = [(dst index, move energy excluding sensing, sensing energy if dst unexplored)]
        self.options: list[list[tuple[int, float, float]]] = []
        for cell in self.cells:
            opts = [(self.index[cell], energy.fixed_j, energy.sense_j[cell])]
            for other, diagonal in grid.neighbours(cell):
                opts.append(
                    (
                        self.index[other],
                        energy.fixed_j + energy.move_cost(diagonal),
                        energy.sense_j[other],
                    )
                )
            self.options.append(opts)
        # The least one new cell costs beyond the reserve: the exploring move's motion (a straight
        # move is the cheapest) and sensing. In "last_move" the reserve is 0, and the robot making
        # the move is active in that transition, so it pays that transition's fixed draw as well.
        self.min_explore_j = energy.move_j + min(energy.sense_j.values())
        if self.mode == "last_move":
            self.min_explore_j += energy.fixed_j
        self.eps = spec.battery_eps

    def _reserve(self, instant: int, deadline: int) -> float:
        """Battery a robot needs at ``instant`` for the fixed draw no plan avoids: staying (the
        cheapest transition) until t_N ("trt"); until ``deadline`` ("completion": the mission, and
        its charging, ends there at the latest); nothing ("last_move": it can power down now)."""
        fixed = self.spec.energy.fixed_j
        if self.mode == "trt":
            return (self.spec.instants - instant) * fixed
        if self.mode == "completion":
            return (deadline - instant) * fixed
        return 0.0

    def _cap(self, bat: float, instant: int, deadline: int) -> int:
        """Most new cells one robot with battery ``bat`` at ``instant`` can still explore by
        ``deadline``: at most one per transition, and each costs at least ``min_explore_j`` beyond
        the reserve."""
        spare = bat - self._reserve(instant, deadline) + self.eps
        return min(deadline - instant, max(0, math.floor(spare / self.min_explore_j)))

    def _successors(
        self, key: _Key, bats: _Bats, instant: int, target: int, deadline: int
    ) -> Iterator[tuple[_Key, _Bats]]:
        explored, positions = key
        need = self._reserve(instant + 1, deadline) - self.eps
        missing = target - explored.bit_count()
        # Robots on the same cell with the same battery are interchangeable: choose a multiset.
        groups: dict[tuple[int, float], int] = {}
        for pos, bat in zip(positions, bats, strict=True):
            groups[(pos, bat)] = groups.get((pos, bat), 0) + 1
        scored: list[tuple[int, list[_Option]]] = []
        for (pos, bat), count in groups.items():
            # Powering down adds no cell and leaves the battery where it is (>= 0): always allowed.
            opts: list[_Option] = [(_OFF, bat, 0)] if self.mode == "last_move" else []
            for dst, move_j, sense_j in self.options[pos]:
                fresh = not explored >> dst & 1
                left = bat - (move_j + sense_j if fresh else move_j)
                if left >= need:
                    opts.append((dst, left, int(fresh) + self._cap(left, instant + 1, deadline)))
            if not opts:
                return
            scored.append((count, opts))
        # Exact pruning: an option survives only if, with every other robot at its best, the
        # counting bound can still reach the target (duplicates only lower the true count).
        best = [max(o[2] for o in opts) for _, opts in scored]
        total_best = sum(count * b for (count, _), b in zip(scored, best, strict=True))
        if total_best < missing:
            return
        per_group: list[list[tuple[_Option, ...]]] = []
        for (count, opts), b in zip(scored, best, strict=True):
            floor_u = missing - (total_best - b)
            kept = [o for o in opts if o[2] >= floor_u]
            per_group.append(list(combinations_with_replacement(kept, count)))
        for combo in product(*per_group):
            # A powered-down robot leaves the state (module docstring): its cell is explored
            # already, and neither its cell nor its battery can matter again.
            active = (r for group in combo for r in group if r[0] != _OFF)
            robots = sorted(active, key=lambda r: (r[0], -r[1]))
            new_explored = explored
            for r in robots:
                new_explored |= 1 << r[0]
            yield (
                (new_explored, tuple(r[0] for r in robots)),
                tuple(r[1] for r in robots),
            )

    def reaches_by(self, target: int, deadline: int) -> bool:
        """Whether some joint plan has ``target`` cells explored at instant ``deadline``, its
        batteries ``>= 0`` throughout under the mode's charging, the mission ending at ``deadline``
        at the latest: every transition to t_N ("trt"), every transition to ``deadline``
        ("completion"), each robot's transitions until it powers down ("last_move")."""
        start = self.index[self.spec.grid.start]
        battery = self.spec.energy.battery_j
        if battery < self._reserve(1, deadline) - self.eps:
            return False
        if target <= 1:
            return True
        level: dict[_Key, list[_Bats]] = {(1 << start, (start,) * self.robots): [(battery,) * self.robots]}
        for instant in range(1, deadline):
            nxt: dict[_Key, list[_Bats]] = {}
            for key, fronts in level.items():
                for bats in fronts:
                    for new_key, new_bats in self._successors(key, bats, instant, target, deadline):
                        have = new_key[0].bit_count()
                        # "trt", "last_move": reached before the deadline, the plan goes on staying
                        # (the reserve pays for it) or powered down. "completion": it is charged to
                        # the deadline, which is more than stopping now charges.
                        if have >= target:
                            return True
                        bound = sum(self._cap(b, instant + 1, deadline) for b in new_bats)
                        if have + bound >= target:
                            _insert(nxt.setdefault(new_key, []), new_bats)
            if not nxt:
                return False
            level = nxt
        return False

    def first_instant_reaching(self, target: int) -> int | None:
        """Smallest instant j at which some joint plan has ``target`` cells explored, under the
        mode's charging (None if none by t_N). Deadlines are tried in increasing order so that the
        counting bound prunes hard; in "completion" the order also makes the first success the
        minimal completion instant (module docstring)."""
        earliest = 1 + math.ceil(max(0, target - 1) / self.robots)
        for deadline in range(earliest, self.spec.instants + 1):
            if self.reaches_by(target, deadline):
                return deadline
        return None


def solve_exhaustively(scenario: Scenario | Mapping[str, Any]) -> OracleAnswer:
    """Algorithm 1 by exhaustive search, under the scenario's energy horizon: the minimal fleet
    size, then the minimal completion."""
    spec = build_spec(scenario)
    target = spec.required_cells
    free = len(spec.grid.free)
    for robots in range(1, spec.total_fleet_size + 1):
        instant = _Search(spec, robots).first_instant_reaching(target)
        if instant is not None:
            return OracleAnswer(
                fleet_size=robots,
                completion_epochs=instant - 1,
                max_explored_cells_with_all=None,
                required_cells=target,
                free_cells=free,
                instants=spec.instants,
            )
    return OracleAnswer(
        fleet_size=None,
        completion_epochs=None,
        max_explored_cells_with_all=max_explored_cells(spec, spec.total_fleet_size),
        required_cells=target,
        free_cells=free,
        instants=spec.instants,
    )


def max_explored_cells(spec: Spec, robots: int) -> int:
    """Most cells ``robots`` robots can have explored at t_N when meeting the target does not end
    the mission (as when it is never met: the figure the fleet search reports), under the mode's
    charging: "completion" then charges every transition, as "trt" does; "last_move" lets each
    robot power down after its last move. 0 when the battery cannot even pay the horizon's fixed
    draw ("trt" and "completion"; a "last_move" robot can always power down at t_1)."""
    search = _Search(spec, robots)
    for target in range(len(spec.grid.free), 0, -1):
        if search.reaches_by(target, spec.instants):
            return target
    return 0


def min_completion_epochs(scenario: Scenario | Mapping[str, Any], robots: int) -> int | None:
    """Smallest completion [epochs] with exactly ``robots`` robots (None if infeasible)."""
    spec = build_spec(scenario)
    instant = _Search(spec, robots).first_instant_reaching(spec.required_cells)
    return None if instant is None else instant - 1
