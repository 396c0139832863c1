"""Valid counting bounds on RP(T, R, kappa), used before (and inside) any solve.

- Reach: by 0-based instant t a robot is at most t moves from the start, so explored cells at t
  are at most the number of cells within t moves.
- Time: a robot explores at most one new cell per transition: explored(t) <= 1 + R * t.
- Energy: every robot pays (P_RX + P_idle) * epoch_s on each of the N - 1 transitions (eq. 8 holds
  up to t_N). What is left caps its exploring moves: the k-th exploring move enters a distinct
  cell and costs at least a straight move plus that cell's sensing and transmission, so at most
  m robots' moves are exploring, with m the largest k whose k cheapest such costs fit.
- Transit (all three at once, for R robots). The proof:

  Give every explored cell other than the start one *explorer*: among the robots that entered
  it at the first instant it was entered, the lowest-numbered. Let k_r(t) be the cells robot r
  is the explorer of by instant t, so explored(t) = 1 + sum_r k_r(t), and let f_r be the least
  BFS distance d(c) from the start of a cell c that r is the explorer of (r explores nothing:
  f_r = infinity).

  (a) Before entering its first such cell c (at distance >= f_r), robot r made at least
      d(c) - 1 >= f_r - 1 moves, each into a cell that was not newly explored by r; each of its
      k_r cells is entered by one more move. So r made at least f_r - 1 + k_r(t) moves by t,
      hence k_r(t) <= t - f_r + 1; and over the whole horizon it pays at least
      fixed * (N - 1) + straight * (f_r - 1 + k_r) + (sensing + P_TX of its k_r cells), all at
      distance >= f_r; so k_r <= e(f_r), the largest k for which the k cheapest such cells fit
      in the battery.
  (b) The cells robots are explorers of are distinct. A robot with f_r <= d is the explorer of
      a cell within distance d, so #{r : f_r <= d} <= A(d), the cells at distance 1..d. Sorted,
      the i-th smallest f is at least g_i, the least d with A(d) >= i (infinity when none).
  (c) The robots with f_r >= f explore only cells at distance in [f, t] by t:
      sum_{r: f_r >= f} k_r(t) <= C_t(f), the number of such cells.

  The most sum_r k_r(t) allowed by (a)-(c) does not grow when some f_r grows (its cap shrinks
  and it joins more of the constraints (c)), so it is at most its value at f = g:
  maximise sum_i k_i with 0 <= k_i <= c_i(t) = min(t - g_i + 1, e(g_i)) and, for each f, the
  nested constraints sum_{i: g_i >= f} k_i <= C_t(f). Nested capacities form a polymatroid
  whose rank is the minimum cut,

      U(t) = 1 + min( sum_i c_i(t),  min_{1 <= f <= t} [ C_t(f) + sum_{i: g_i < f} c_i(t) ] ),

  and explored(t) <= U(t). With every g_i = 1 (room near the start for every robot) this is the
  energy bound above; where the cells near the start are few, every further robot pays its
  transit out of its battery and its time.

The bounds are combined per instant: E(0) = 1, E(t) = min(E(t-1) + R, U(t)) (U(t) includes the
reach bound, its f = 1 term).

Several launch points, several kinds (the same proof, with these changes):

- d(c) is the distance from the nearest launch point. A robot's first explored cell c is not its
  own start, so it made at least max(1, d(c)) - 1 moves before it: launch cells not used as
  starts count as cells at distance 1. With L launch points, L0 = min(L, R) of them at most
  are explored at instant 0, and the bound is L0 + U'(t), U' counting L - L0 launch cells at
  distance 1 (the sum L0 + U' cannot fall when L0 grows: each used launch point adds one cell
  and takes at most one from the candidates). With one launch point this is the bound above.
- Robots of different kinds have different caps e_r(f). Slot i of (b) may hold any robot, so
  c_i(t) uses the largest e_r(g_i) of the trial's robots; and the sum over all robots is also
  at most sum_r min(t, e_r(1)), each robot's own energy bound.

Energy horizons (:mod:`app.planner.compile.horizon`), the same proof with what each robot is
sure to pay in (a):

- "completion": every robot pays the fixed draw up to tau. For a bound at instant t <= tau, the
  robot has paid fixed * t plus the moves and cells it made by t, so its cells by t are at most
  e_t(f), the cap of the budget B - fixed * t. That bounds explored(t) for t <= tau only; past
  tau the robots stay, so :meth:`ExplorationBound.explored_upper_bounds` returns the running
  maximum, and once some robot cannot pay fixed * t no plan lasts to t.
- "last_move": a robot is powered down after its last move, so it pays the fixed draw on every
  transition with a move at least: each of its f - 1 + k moves costs fixed + straight, from the
  whole battery.
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass, field

from app.planner.compile.energy import EnergyModel, battery_tolerance_j
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot

RobotsArg = int | tuple[Robot, ...]
"""A trial's robots, or a number of robots of the fleet's one kind from its one start."""


_TeamKey = tuple[tuple[int, float, tuple[int, ...], bool], ...]
"""(kind, first battery, starts, sent) of each robot of a trial, sorted."""


@dataclass(frozen=True)
class _Starts:
    base: int
    """Cells explored at instant 0 at most (those for sure, plus L0 launch cells)."""
    cum: list[int]
    """cum[d]: candidate cells at distance 1..d (cum[0] = 0)."""
    fixed: frozenset[int]
    """Cells explored at instant 0 for sure."""


@dataclass(frozen=True)
class _TeamParts:
    starts: _Starts
    gs: list[int | None]
    """g_1 <= ... <= g_R (:meth:`ExplorationBound.first_distances`)."""
    classes: list[_ClassCaps]
    """e(f) of each robot class of the team."""
    own_caps: list[_ClassCaps]
    """The caps of each robot's class (its e_r(1))."""


def _team_key(team: tuple[Robot, ...]) -> _TeamKey:
    return tuple(sorted((r.kind, r.battery_j, r.starts, r.robot_id is None) for r in team))


@dataclass
class ExplorationBound:
    instance: Instance
    distance: list[int]
    """Moves from the nearest start (launch point or robot in the field) to each cell (-1 when
    unreachable)."""
    at_distance: list[int]
    """Cells at each distance d = 0..N-1 from the nearest start (starts at 0)."""
    _caps: dict[tuple[int, float, frozenset[int]], _ClassCaps] = field(default_factory=dict)
    _cache: dict[_TeamKey, list[int]] = field(default_factory=dict)
    _starts_cache: dict[_TeamKey, _Starts] = field(default_factory=dict)
    _parts_cache: dict[_TeamKey, _TeamParts] = field(default_factory=dict)

    # --- the fleet's one kind from its one start (the paper's case) -----------------------------

    @property
    def reach_by_instant(self) -> list[int]:
        """Cells within t moves of a launch point, by instant t (the reach bound)."""
        return list(itertools.accumulate(self.at_distance))

    @property
    def exploring_moves_per_robot(self) -> int:
        """m of the energy bound for the fleet's one kind with a full battery: e(1)."""
        kind = self.instance.single_kind
        return self._class_caps(0, kind.energy.battery_j)(1)

    @property
    def energy_caps(self) -> dict[int, int]:
        """e(f) computed so far for the fleet's one kind with a full battery (for tests)."""
        kind = self.instance.single_kind
        return dict(self._class_caps(0, kind.energy.battery_j).known)

    @property
    def survives_horizon(self) -> bool:
        """False when the fixed draw alone empties a full battery of every kind before t_N."""
        return any(self._survives(i, k.energy.battery_j) for i, k in enumerate(self.instance.kinds))

    # --- any trial -------------------------------------------------------------------------------

    def team(self, robots: RobotsArg) -> tuple[Robot, ...]:
        return self.instance.robots((robots,)) if isinstance(robots, int) else robots

    def team_survives(self, robots: RobotsArg) -> bool:
        """Every robot of the trial can pay the fixed draw up to t_N."""
        return all(self._survives(r.kind, r.battery_j) for r in self.team(robots))

    def _survives(self, kind: int, battery_j: float) -> bool:
        """The robot can pay the fixed draw it owes when the mission lasts to t_N (the target
        not met): to t_N, except under "last_move", where a robot is powered down at no cost."""
        if self.instance.energy_horizon == "last_move":
            return True
        energy = self.instance.kinds[kind].energy
        n = self.instance.instants
        return battery_j - energy.fixed_j * (n - 1) >= -battery_tolerance_j(energy)

    def _starts(self, team: tuple[Robot, ...]) -> _Starts:
        """What is explored at instant 0 and what is left to explore, for this trial's robots.

        Certainly explored: ``explored_at_start``, the cells of robots in the field and, when
        robots are sent from one launch point, that point. With several launch points, L0 =
        min(robots sent, launch cells not yet explored) of them at most, and the rest count as
        candidates at distance 1 (module docstring)."""
        key = _team_key(team)
        cached = self._starts_cache.get(key)
        if cached is not None:
            return cached
        instance = self.instance
        fixed = set(instance.explored_at_start)
        fixed.update(c for r in team if r.robot_id is not None for c in r.starts)
        sent = sum(1 for r in team if r.robot_id is None)
        launch = {p.cell for p in instance.launch}
        spare: set[int] = set()
        if sent and len(launch) == 1:
            fixed |= launch
        elif sent:
            spare = launch - fixed
        used = min(sent, len(spare))
        n = instance.instants
        counts = [0] * n
        for c, d in enumerate(self.distance):
            if 0 <= d < n and c not in fixed and c not in spare:
                counts[max(1, d) if n > 1 else 0] += 1
        if n > 1:
            counts[1] += len(spare) - used
        out = _Starts(len(fixed) + used, list(itertools.accumulate(counts)), frozenset(fixed))
        self._starts_cache[key] = out
        return out

    def first_distances(self, robots: RobotsArg) -> list[int | None]:
        """g_1 <= ... <= g_R: the least distance of a cell the i-th robot can be the explorer of
        (None: every cell within the horizon is some earlier robot's)."""
        team = self.team(robots)
        return self._first_distances(len(team), self._starts(team).cum)

    @staticmethod
    def _first_distances(robots: int, cum: list[int]) -> list[int | None]:
        gs: list[int | None] = []
        d = 0
        for i in range(1, robots + 1):
            while cum[d] < i and d + 1 < len(cum):
                d += 1
            gs.append(d if cum[d] >= i and d >= 1 else None)
        return gs

    def exploring_moves(self, robot: Robot, team: tuple[Robot, ...] | None = None) -> int:
        """m of the energy bound for one robot (its kind, its first battery) of ``team``
        (default: itself alone): e(1)."""
        fixed = self._starts(team if team is not None else (robot,)).fixed
        return self._class_caps(robot.kind, robot.battery_j, fixed)(1)

    def _class_caps(self, kind: int, battery_j: float, fixed: frozenset[int] | None = None) -> _ClassCaps:
        """e(f) for robots of ``kind`` starting with ``battery_j``, the cells ``fixed`` explored
        at instant 0 for sure (default: the fleet's one launch cell, or none with several)."""
        if fixed is None:
            launch = self.instance.launch
            fixed = frozenset({launch[0].cell}) if len(launch) == 1 else frozenset()
        key = (kind, battery_j, fixed)
        if key not in self._caps:
            energy = self.instance.kinds[kind].energy
            self._caps[key] = _ClassCaps(self.instance, self.distance, energy, battery_j, fixed)
        return self._caps[key]

    def transit_bound(self, robots: RobotsArg, t: int, gs: list[int | None] | None = None) -> int:
        """U(t) of the module docstring: the cells explored at instant 0 plus the most cells the
        robots can be explorers of by t (``gs``: :meth:`first_distances`, when already known)."""
        team = self.team(robots)
        parts = self._parts(team)
        used, cum = parts.starts.base, parts.starts.cum
        if t == 0:
            return used
        if gs is None:
            gs = parts.gs
        caps = [
            0 if g is None or g > t else min(t - g + 1, max(e.at(g, t) for e in parts.classes)) for g in gs
        ]
        own = sum(min(t, e.at(1, t)) for e in parts.own_caps)
        best = min(sum(caps), own)
        # C_t(f) + sum_{g_i < f} c_i(t): between two distinct g values the sum is constant and
        # C_t(f) falls with f, so only f = each g_i <= t, and f = t, need checking.
        below = 0
        candidates = sorted({g for g in gs if g is not None and g <= t} | {t})
        k = 0
        horizon = min(t, len(cum) - 1)
        for f in candidates:
            while k < len(gs) and gs[k] is not None and gs[k] < f:  # type: ignore[operator]
                below += caps[k]
                k += 1
            best = min(best, cum[horizon] - cum[f - 1] + below)
        return used + best

    def _parts(self, team: tuple[Robot, ...]) -> _TeamParts:
        """What the transit bound of ``team`` needs at every instant, computed once per team."""
        key = _team_key(team)
        parts = self._parts_cache.get(key)
        if parts is None:
            starts = self._starts(team)
            classes = sorted({(r.kind, r.battery_j) for r in team})
            parts = _TeamParts(
                starts=starts,
                gs=self._first_distances(len(team), starts.cum),
                classes=[self._class_caps(k, b, starts.fixed) for k, b in classes],
                own_caps=[self._class_caps(r.kind, r.battery_j, starts.fixed) for r in team],
            )
            self._parts_cache[key] = parts
        return parts

    def reach(self, robots: RobotsArg, t: int) -> int:
        """The reach bound: cells explored at instant 0 at most plus the cells within t moves of a
        start that are left to explore."""
        starts = self._starts(self.team(robots))
        return starts.base + starts.cum[min(t, len(starts.cum) - 1)]

    def explored_upper_bounds(self, robots: RobotsArg) -> list[int]:
        """E(t), an upper bound on cells explored by each 0-based instant t:

        E(0) = L0,  E(t) = min(E(t-1) + R, U(t)),

        U the transit bound of the module docstring (which includes the reach, time and energy
        bounds). All zero when some robot cannot pay the fixed draw up to t_N ("trt").

        Under "completion" U(t) has the budget a robot has left at t (it pays the fixed draw up
        to tau), so E(t) bounds explored(t) for t <= tau, and no plan has tau >= t once some
        robot cannot pay the draw to t. Past tau the robots stay: explored(t) = explored(tau).
        So the bound returned is the running maximum of E over the instants the robots last,
        valid at every instant."""
        team = self.team(robots)
        key = _team_key(team)
        if key in self._cache:
            return self._cache[key]
        n = self.instance.instants
        if not team:
            # Nobody in the field and nobody sent (a replan): what was explored before stays.
            bounds = [self._starts(team).base] * n
        elif not self.team_survives(team) and self.instance.energy_horizon != "completion":
            bounds = [0] * n
        else:
            bounds = [self.transit_bound(team, 0)]
            caps = self._parts(team).own_caps
            for t in range(1, n):
                if not all(e.lasts(t) for e in caps):
                    bounds.extend([max(bounds)] * (n - t))
                    break
                bounds.append(min(bounds[-1] + len(team), self.transit_bound(team, t)))
            if self.instance.energy_horizon == "completion":
                bounds = list(itertools.accumulate(bounds, max))
        self._cache[key] = bounds
        return bounds

    def max_explored(self, robots: RobotsArg, t: int) -> int:
        """Upper bound on cells explored by 0-based instant t with these robots."""
        return self.explored_upper_bounds(robots)[t]

    def completion_lower_bound(self, robots: RobotsArg, required: int) -> int | None:
        """Smallest t (epochs) at which ``required`` cells might be explored; None if never."""
        for t, bound in enumerate(self.explored_upper_bounds(robots)):
            if bound >= required:
                return t
        return None


class _ClassCaps:
    """e(f) for one robot class (kind and first battery): the most cells at distance >= f a
    robot can be the explorer of, after f - 1 transit moves, within the battery left above the
    fixed draw (and at most one per transition). The candidates are the cells not explored at
    instant 0 for sure (``fixed``), each at distance max(1, d).

    The fixed draw depends on the energy horizon (:mod:`app.planner.compile.horizon`):
    "trt" pays it on all N - 1 transitions, so the budget is B - fixed (N - 1); "completion" on
    the transitions up to the completion instant tau, so a bound at instant t <= tau has the
    budget B - fixed t (``at(f, t)``); "last_move" at least on every transition with a move
    (a robot is powered down only after its last one), so each of the f - 1 + k moves costs
    fixed + straight and the budget is B. For each f the cheapest cells' cumulative costs are
    computed once; a cap is then one bisection."""

    def __init__(
        self,
        instance: Instance,
        dist: list[int],
        energy: EnergyModel,
        battery_j: float,
        fixed: frozenset[int],
    ) -> None:
        n = instance.instants
        self.instants = n
        self.horizon = instance.energy_horizon
        self.fixed_j = energy.fixed_j
        self.step_j = energy.move_straight_j + (energy.fixed_j if self.horizon == "last_move" else 0.0)
        tolerance = battery_tolerance_j(energy)
        self.battery_j = battery_j + tolerance
        if self.horizon == "trt":
            self.budget_j = battery_j - energy.fixed_j * (n - 1) + tolerance
        else:
            self.budget_j = self.battery_j
        self.by_cost = sorted(
            (energy.explore_j[c], max(1, d)) for c, d in enumerate(dist) if 0 <= d <= n - 1 and c not in fixed
        )
        self.known: dict[int, int] = {}
        self._sums: dict[int, list[float]] = {}

    def _totals(self, f: int) -> list[float]:
        """The energy of f - 1 transit moves and then the k + 1 cheapest cells at distance >= f
        entered, for each k (non-decreasing)."""
        totals = self._sums.get(f)
        if totals is None:
            step = self.step_j
            spent = step * (f - 1)
            totals = []
            for cost, d in self.by_cost:
                if d >= f:
                    totals.append(spent + step + cost)
                    spent += step + cost
            self._sums[f] = totals
        return totals

    def _cap(self, f: int, budget_j: float) -> int:
        return max(0, min(self.instants - f, bisect.bisect_right(self._totals(f), budget_j)))

    def __call__(self, f: int) -> int:
        """e(f) over the whole horizon (for "completion", the most over every instant)."""
        if f not in self.known:
            if self.horizon == "completion":
                times = range(f, self.instants)
                self.known[f] = max((min(t - f + 1, self.at(f, t)) for t in times), default=0)
            else:
                self.known[f] = self._cap(f, self.budget_j)
        return self.known[f]

    def at(self, f: int, t: int) -> int:
        """e(f) for the cells a robot explores by instant t <= tau (what its battery pays by
        then; the time cap t - f + 1 is the caller's)."""
        if self.horizon != "completion":
            return self(f)
        return self._cap(f, self.battery_j - self.fixed_j * t)

    def lasts(self, t: int) -> bool:
        """Whether the robot can pay the fixed draw it owes by instant t (for "completion", every
        robot pays it up to the completion instant)."""
        return self.horizon != "completion" or self.battery_j - self.fixed_j * t >= 0


def exploration_bound(instance: Instance) -> ExplorationBound:
    n = instance.instants
    dist = instance.distance
    at_distance = [0] * n
    for d in dist:
        if 0 <= d < n:
            at_distance[d] += 1
    return ExplorationBound(instance, dist, at_distance)


def describe_infeasibility(bound: ExplorationBound, instance: Instance, robots: RobotsArg) -> str:
    """Why these robots cannot explore K cells by t_N, in words with the numbers."""
    team = bound.team(robots)
    n, k = instance.instants, instance.required_cells
    count = len(team)
    for robot in team:
        if instance.energy_horizon == "trt" and not bound.team_survives((robot,)):
            e = instance.kinds[robot.kind].energy
            whose = f" of profile {instance.kinds[robot.kind].name!r}" if len(instance.kinds) > 1 else ""
            return (
                f"energy: the fixed draw {e.fixed_j:g} J x {n - 1} transitions exceeds the battery "
                f"{robot.battery_j:g} J{whose}"
            )
    at_start = bound.transit_bound(team, 0)
    reach = bound.reach(team, n - 1)
    if reach < k:
        where = "the start" if len(instance.launch) == 1 else "a launch point"
        if instance.replanning:
            where = "a robot in the field or a launch point"
        return f"reach: only {reach} cells are within {n - 1} moves of {where}, {k} required"
    if at_start + count * (n - 1) < k:
        most = at_start + count * (n - 1)
        return f"time: at most {at_start} + {count} x {n - 1} = {most} cells by t_N, {k} required"
    caps = [bound.exploring_moves(robot) for robot in team]
    if at_start + sum(caps) < k:
        if len(set(caps)) == 1:
            m = caps[0]
            return (
                f"energy: each robot can afford at most {m} exploring moves, so at most "
                f"{at_start} + {count} x {m} = {at_start + count * m} cells, {k} required"
            )
        return (
            f"energy: the robots can afford at most {sum(caps)} exploring moves together, so at "
            f"most {at_start + sum(caps)} cells, {k} required"
        )
    return (
        f"reach, time, energy and transit: cells within t moves of the start, at most {count} new "
        "cells per epoch, and robots that must first cross explored cells (paying motion and "
        f"time) allow at most {bound.max_explored(team, n - 1)} cells by t_N, {k} required"
    )
