"""Improving a plan by re-routing one robot at a time: a large-neighbourhood search.

A move takes one robot r and an instant t0, keeps r's path up to t0 and every other robot's
whole path, and plans r again from t0 (:func:`_reroute`). r enters a neighbour that is still
unexplored when it gets there: in half of the moves only cells no other robot ever visits, in
the others also cells it reaches before another robot does (taking those over is how robots
come to share a region and finish sooner). It takes the cheapest such move first (a side move
before a diagonal one: where energy binds it pays for more cells), then one no other robot
visits, then the one with the fewest such neighbours (Warnsdorff's rule, as the constructive
plan); with none it walks a shortest path to the nearest such cell. It moves only when its
battery still pays the fixed draw of every later transition (eq. 8). The joint plan is then
replayed (:class:`Solution`, the check of every plan): a move is kept when the batteries hold
and the plan is no worse, by

1. reaching K (ERR) within the horizon, then the earliest completion, then the most cells
   explored up to it (the area under the explored curve, which guides toward an earlier
   completion);
2. for a plan that does not reach K, the most cells explored by the last instant.

Equal plans are kept too, so the search walks plateaus. Another robot's battery can fall where
r's old path explored a cell first that it enters later; the replay catches that.

Work is counted, not timed (as in :mod:`app.planner.heuristics.greedy`): one unit per cell
looked at while re-routing and one per robot transition replayed, so that a seed gives the same
plan on any machine. The search stops at ``max_work`` units, when the plan reaches the
completion lower bound (optimal), after ``stall_work`` units without a better plan or once K is
reached (when the caller asks for either), or at the deadline of ``stop`` (the best plan so far is
kept).
"""

from __future__ import annotations

import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from app.planner.compile.energy import EnergyModel, battery_tolerance_j
from app.planner.compile.grid import Grid
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import Solution
from app.planner.types.stopping import Stopper

_NEVER = 1 << 30
"""The first-visit instant of a cell no other robot visits."""


@dataclass(frozen=True)
class Improved:
    solution: Solution
    """The best plan found (the plan given when no move improved it)."""
    work: int
    moves: int
    """Re-routings tried."""
    improvements: int
    """Re-routings that made the plan strictly better."""


def plan_score(instance: Instance, solution: Solution) -> tuple[int, int, int]:
    """The order of rules 1 and 2 above (higher is better); its first two terms order plans toward K
    (reached, then the earlier completion; else the more cells explored)."""
    explored = solution.replay.explored_by_instant
    if explored[-1] >= instance.required_cells:
        completion = solution.completion_epochs
        return 1, -completion, sum(explored[: completion + 1])
    return 0, explored[-1], 0


def improve(
    instance: Instance,
    team: tuple[Robot, ...],
    paths: list[list[int]],
    *,
    seed: int,
    max_work: int,
    completion_lower_bound: int = 0,
    stop: Stopper | None = None,
    on_better: Callable[[Solution], None] | None = None,
    stall_work: int | None = None,
    until_target: bool = False,
) -> Improved:
    """Re-route robots of ``paths`` (a plan of ``team`` whose batteries hold) while ``max_work``
    units last; the best plan found. ``on_better`` is told of each plan that reaches K first or
    completes earlier than every plan before it (at most once per epoch gained: progress).
    With ``stall_work`` the search also stops after that many units without a strictly better
    plan; with ``until_target``, as soon as a plan reaches K (for a caller that only needs one)."""
    best = Solution.replayed(instance, [list(p) for p in paths], team)
    if not team or not best.battery_ok:
        return Improved(best, 0, 0, 0)
    rng = random.Random(seed)
    score = plan_score(instance, best)
    n = instance.instants
    work = moves = improvements = 0
    transitions = len(team) * (n - 1)
    gained_at = 0
    while work < max_work:
        if score[0] == 1 and (until_target or -score[1] <= completion_lower_bound):
            break  # K reached, as asked, or optimal: the completion meets its lower bound
        if stall_work is not None and work - gained_at >= stall_work:
            break
        if stop is not None and moves % 16 == 0 and stop.expired():
            break
        r = rng.randrange(len(team))
        t0 = _start_instant(rng, best.paths[r], n)
        take_over = rng.random() < 0.5
        owed = _owed_instants(instance, best)
        candidate, used = _reroute(instance, team, best.paths, r, t0, take_over, rng, owed)
        work += used + transitions
        moves += 1
        solution = Solution.replayed(instance, candidate, team)
        if not solution.battery_ok:
            continue
        new = plan_score(instance, solution)
        if new >= score:
            if new > score:
                improvements += 1
                gained_at = work
            if on_better is not None and new[:2] > score[:2]:
                on_better(solution)
            best, score = solution, new
    return Improved(best, work, moves, improvements)


def _owed_instants(instance: Instance, best: Solution) -> int:
    """The instants up to which a re-routed robot keeps the fixed draw in reserve: t_N under
    "trt"; the current plan's completion instant under "completion" (a plan no worse completes
    by then, and pays the draw no later); none under "last_move" (a robot that cannot afford a
    move powers down). The replay decides, whatever the reserve."""
    horizon = instance.energy_horizon
    if horizon == "last_move":
        return 0
    if horizon == "completion" and best.completion_epochs < instance.instants:
        return best.completion_epochs + 1
    return instance.instants


def _start_instant(rng: random.Random, path: list[int], n: int) -> int:
    """Where a re-routing starts: half of them from the launch (the whole path), the others at a
    random instant before the robot's last move."""
    if rng.random() < 0.5:
        return 0
    last_move = max((t for t in range(1, n) if path[t] != path[t - 1]), default=0)
    return rng.randrange(max(1, last_move))


def _reroute(
    instance: Instance,
    team: tuple[Robot, ...],
    paths: list[list[int]],
    r: int,
    t0: int,
    take_over: bool,
    rng: random.Random,
    owed: int,
) -> tuple[list[list[int]], int]:
    """``paths`` with robot r planned again from instant t0 (the others fixed), and the work.
    r heads for cells no other robot visits, and with ``take_over`` also for cells it reaches
    before another robot does; it keeps the fixed draw to instant ``owed`` - 1 in reserve."""
    grid = instance.grid
    neighbours = grid.neighbours
    energy: EnergyModel = instance.kinds[team[r].kind].energy
    n = instance.instants
    first_visit: dict[int, int] = {c: -1 for c in instance.explored_at_start}
    for q, path in enumerate(paths):
        if q == r:
            continue
        for t, c in enumerate(path):
            if first_visit.get(c, _NEVER) > t:
                first_visit[c] = t
    mine: set[int] = set()
    own = paths[r]
    battery = team[r].battery_j
    for t in range(t0 + 1):
        if t > 0:
            j = own[t]
            explores = j not in mine and first_visit.get(j, _NEVER) >= t
            battery -= energy.transition_j(grid, own[t - 1], j, explores)
        mine.add(own[t])
    new = own[: t0 + 1]
    c = new[-1]
    work = 0
    route: list[int] = []
    tolerance = battery_tolerance_j(energy)

    def unexplored_at(j: int, t: int) -> bool:
        """Whether j is still unexplored at instant t (nobody has been there before t)."""
        return j not in mine and first_visit.get(j, _NEVER) >= t

    def wanted(j: int, t: int) -> bool:
        """Whether r heads for j, arriving at instant t."""
        return unexplored_at(j, t) and (take_over or j not in first_visit)

    for t in range(t0, n - 1):
        budget = battery - energy.fixed_j * max(0, owed - 2 - t) + tolerance
        step, cost = _explore_step(grid, energy, c, t + 1, budget, wanted, first_visit, rng)
        work += len(neighbours[c])
        if step is None:
            if not route or not wanted(route[-1], t + len(route)):
                route, looked = _route_to_unexplored(neighbours, c, t, wanted)
                work += looked
            step = c
            if route:
                j = route[0]
                move_cost = energy.transition_j(grid, c, j, unexplored_at(j, t + 1))
                if move_cost <= budget:
                    step, cost = j, move_cost
                    route = route[1:]
                else:
                    route = []
            if step == c:
                cost = energy.fixed_j
        else:
            route = []
        battery -= cost
        new.append(step)
        mine.add(step)
        c = step
    out = [list(p) for p in paths]
    out[r] = new
    return out, work


def _explore_step(
    grid: Grid,
    energy: EnergyModel,
    c: int,
    arrival: int,
    budget_j: float,
    wanted: Callable[[int, int], bool],
    first_visit: dict[int, int],
    rng: random.Random,
) -> tuple[int | None, float]:
    """The best affordable neighbour of c ``wanted`` at ``arrival`` (still unexplored then), and its cost: the
    cheapest, then one no other robot ever visits (rather than one another robot reaches later),
    then the fewest such neighbours of its own (Warnsdorff), then chance; (None, 0) when there
    is none."""
    best: tuple[float, bool, int, float, int] | None = None
    for j in grid.neighbours[c]:
        if not wanted(j, arrival):
            continue
        cost = energy.transition_j(grid, c, j, True)
        if cost > budget_j:
            continue
        later = sum(1 for q in grid.neighbours[j] if q != c and wanted(q, arrival + 1))
        key = (cost, j in first_visit, later, rng.random(), j)
        if best is None or key < best:
            best = key
    if best is None:
        return None, 0.0
    return best[4], best[0]


def _route_to_unexplored(
    neighbours: list[list[int]], source: int, t: int, wanted: Callable[[int, int], bool]
) -> tuple[list[int], int]:
    """A shortest path (without ``source``, left at instant t) to the nearest cell ``wanted``
    when the robot gets there, and the cells looked at; [] when there is none."""
    depth = {source: 0}
    parent = {source: source}
    queue = deque([source])
    looked = 0
    while queue:
        x = queue.popleft()
        looked += 1
        for y in neighbours[x]:
            if y in parent:
                continue
            parent[y] = x
            depth[y] = depth[x] + 1
            if wanted(y, t + depth[y]):
                path = [y]
                while parent[path[-1]] != source:
                    path.append(parent[path[-1]])
                path.reverse()
                return path, looked
            queue.append(y)
    return [], looked
