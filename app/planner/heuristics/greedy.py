"""A constructive plan: randomised greedy exploration with energy checked at every move.

It gives a feasible plan (an upper bound on completion) quickly. When its completion equals the
counting lower bound of :mod:`app.planner.compile.bounds`, the plan is optimal without any MILP.

Rules of one transition t -> t+1, robots in a random order:
- a robot enters an unexplored neighbour nobody else has claimed this transition, if it can
  afford it and still pay the fixed draw of every later transition; among several it prefers the
  one with the fewest unexplored neighbours (Warnsdorff's rule: do not strand cells), then the
  cheaper move, then chance;
- otherwise it walks one step along a shortest path toward the nearest unexplored cell that no
  other robot is heading for, if it can afford the motion;
- otherwise it stays.
Once K cells are explored every robot stays: the rest of the horizon costs only the fixed draw.

Work is counted, not timed, so that a seed gives the same plan on any machine. One work unit is
one cell looked at: a neighbour ranked as an exploring move, a cell taken off the breadth-first
queue toward the nearest unexplored cell, or a robot's transition (so that staying counts too).
Restarts stop once a fleet size's runs have used ``max_work`` units (a run that has started
finishes) or after ``max_restarts`` runs. A deadline ends the run in progress: its robots stay
for the rest of the horizon, which the energy reserve always pays for, so it is still a plan.
"""

from __future__ import annotations

import dataclasses
import math
import random
from collections import deque
from dataclasses import dataclass

from app.planner.compile.energy import battery_tolerance_j
from app.planner.compile.horizon import ends_at_completion
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.compile.starts import assign_starts
from app.planner.types.errors import PlannerError
from app.planner.types.stopping import Stopper

_TOL = 1e-9
_POLL_EVERY = 8
"""Transitions between two polls of the stop request and the deadline inside a run."""


@dataclass(frozen=True)
class Constructed:
    paths: list[list[int]]
    explored_by_instant: list[int]
    reached_target: bool
    completion_epochs: int
    """Instants with fewer than K cells explored (N when K is never reached)."""
    work: int = 0
    """Work units spent (of this run, or of all runs for :func:`construct`)."""
    runs: int = 1
    """Greedy runs made (for :func:`construct`)."""


class _Run:
    """The state of one greedy run: explored cells, robots' cells, batteries, paths, routes."""

    def __init__(
        self,
        instance: Instance,
        team: tuple[Robot, ...],
        rng: random.Random,
        cheapest_first: bool,
        charged_instants: int,
    ) -> None:
        grid = instance.grid
        self.instance = instance
        self.charged_instants = charged_instants
        self.rng = rng
        self.cheapest_first = cheapest_first
        self.neighbours = grid.neighbours
        self.energies = [instance.kinds[robot.kind].energy for robot in team]
        starts = assign_starts(instance, team)
        self.explored = [False] * grid.free_count
        for c in (*starts, *instance.explored_at_start):
            self.explored[c] = True
        self.count = sum(self.explored)
        self.unexplored_nbrs = [
            sum(1 for j in self.neighbours[c] if not self.explored[j]) for c in range(grid.free_count)
        ]
        self.positions = list(starts)
        self.battery = [robot.battery_j for robot in team]
        self.paths = [[c] for c in starts]
        self.counts = [self.count]
        self.routes: dict[int, list[int]] = {}
        self.order = list(range(len(team)))
        self.work = 0

    def transition(self, t: int, stay: bool) -> None:
        """Move every robot from instant t to t+1 (all stay when ``stay``)."""
        self.work += len(self.order)
        entered: list[int] = []
        if stay:
            for r in range(len(self.battery)):
                self.battery[r] -= self.energies[r].fixed_j
        else:
            later = max(0, self.charged_instants - 2 - t)
            self.rng.shuffle(self.order)
            claimed: set[int] = set()
            targets = {route[-1] for route in self.routes.values()}
            for r in self.order:
                energy = self.energies[r]
                reserve_j = energy.fixed_j * later - battery_tolerance_j(energy)
                budget_j = self.battery[r] - reserve_j
                if not self._explore(r, budget_j, claimed, entered):
                    self._walk(r, budget_j, claimed, targets, entered)
        for j in entered:
            if not self.explored[j]:
                self.explored[j] = True
                self.count += 1
                for q in self.neighbours[j]:
                    self.unexplored_nbrs[q] -= 1
        for r, path in enumerate(self.paths):
            path.append(self.positions[r])
        self.counts.append(self.count)

    def _explore(self, r: int, budget_j: float, claimed: set[int], entered: list[int]) -> bool:
        """Enter the best affordable unexplored neighbour nobody claimed; False if there is none."""
        energy, grid = self.energies[r], self.instance.grid
        explored, unexplored_nbrs = self.explored, self.unexplored_nbrs
        c = self.positions[r]
        candidates = self.neighbours[c]
        self.work += len(candidates)
        best: tuple[float, float, float, int] | None = None
        for j in candidates:  # the hot loop of the greedy: locals only
            if explored[j] or j in claimed:
                continue
            cost = energy.transition_j(grid, c, j, True)
            if cost > budget_j:
                continue
            nbrs = unexplored_nbrs[j]
            rank: tuple[float, float] = (cost, nbrs) if self.cheapest_first else (nbrs, cost)
            key = (*rank, self.rng.random(), j)
            if best is None or key < best:
                best = key
        if best is None:
            return False
        j = best[3]
        claimed.add(j)
        self.routes.pop(r, None)
        self.positions[r] = j
        self.battery[r] -= energy.transition_j(grid, c, j, True)
        entered.append(j)
        return True

    def _walk(
        self, r: int, budget_j: float, claimed: set[int], targets: set[int], entered: list[int]
    ) -> None:
        """One step toward the nearest unexplored cell no other robot heads for, or stay."""
        energy, grid = self.energies[r], self.instance.grid
        c = self.positions[r]
        route = self.routes.get(r)
        if route is not None and (self.explored[route[-1]] or route[-1] in claimed):
            route = None
        if route is None:
            route = self._nearest_target(c, targets | claimed)
            if route is None:
                route = self._nearest_target(c, claimed)
        j = route[0] if route else c
        if j in claimed:
            j = c
        cost = energy.transition_j(grid, c, j, not self.explored[j])
        if j == c or cost > budget_j:
            self.routes.pop(r, None)
            self.battery[r] -= energy.transition_j(grid, c, c, False)
            return
        self.positions[r] = j
        self.battery[r] -= cost
        if not self.explored[j]:
            claimed.add(j)
            entered.append(j)
        rest = route[1:] if route else []
        if rest:
            self.routes[r] = rest
            targets.add(rest[-1])
        else:
            self.routes.pop(r, None)

    def _nearest_target(self, source: int, taken: set[int]) -> list[int] | None:
        """Shortest path (excluding ``source``) to the nearest unexplored cell not in ``taken``."""
        neighbours, explored = self.neighbours, self.explored
        parent = {source: source}
        queue = deque([source])
        visited = 0
        path: list[int] | None = None
        while queue and path is None:
            c = queue.popleft()
            visited += 1
            for j in neighbours[c]:
                if j in parent:
                    continue
                parent[j] = c
                if not explored[j] and j not in taken:
                    path = [j]
                    while parent[path[-1]] != source:
                        path.append(parent[path[-1]])
                    path.reverse()
                    break
                queue.append(j)
        self.work += visited
        return path

    def hold(self, instants: int) -> None:
        """Every robot stays for ``instants`` more instants (past a shortened horizon, where no
        energy horizon but "trt" charges anything; the batteries are not followed further)."""
        for path in self.paths:
            path.extend([path[-1]] * instants)
        self.counts.extend([self.count] * instants)

    def result(self) -> Constructed:
        k = self.instance.required_cells
        reached = self.counts[-1] >= k
        completion = sum(1 for x in self.counts if x < k)
        return Constructed(self.paths, self.counts, reached, completion, self.work)


def greedy_once(
    instance: Instance,
    robots: int | tuple[Robot, ...],
    rng: random.Random,
    stop_at_target: bool,
    cheapest_first: bool = False,
    stop: Stopper | None = None,
    horizon: int | None = None,
) -> Constructed:
    """One randomised greedy run of ``robots`` (a number of the fleet's one kind, or the robots
    of a trial); ``cheapest_first`` ranks moves by energy before Warnsdorff's rule (for when
    batteries bind). Past the deadline of ``stop`` every robot stays.

    The energy reserve follows the energy horizon (:mod:`app.planner.compile.horizon`): the
    fixed draw of every later transition to t_N ("trt"); with a ``horizon``, to instant
    ``horizon - 1``, after which every robot stays ("completion" and "last_move": a plan that
    meets K by then pays the draw to its completion, no later); else none under "last_move" (a
    robot that cannot afford a move powers down, and the waits it was charged before a move are
    what the replay charges)."""
    team = instance.robots((robots,)) if isinstance(robots, int) else robots
    n = instance.instants
    if horizon is not None and not ends_at_completion(instance.energy_horizon):
        raise PlannerError("a shortened horizon is a plan only when the mission ends at completion")
    last = n if horizon is None else max(1, min(n, horizon))
    charged = 0 if instance.energy_horizon == "last_move" and horizon is None else last
    run = _Run(instance, team, rng, cheapest_first, charged)
    k = instance.required_cells
    out_of_time = False
    for t in range(last - 1):
        if stop is not None and not out_of_time and t % _POLL_EVERY == 0:
            out_of_time = stop.expired()
        run.transition(t, stay=out_of_time or (stop_at_target and run.count >= k))
    run.hold(n - last)
    return run.result()


def construct(
    instance: Instance,
    robots: int | tuple[Robot, ...],
    *,
    seed: int = 0,
    max_restarts: int = 64,
    max_work: int | None = None,
    target_completion: int | None = None,
    stop: Stopper | None = None,
) -> Constructed:
    """Best of several randomised greedy runs: reaches K earliest, else explores the most.

    Runs alternate the two move rankings. Stops early when a run reaches ``target_completion``
    (the counting lower bound), when the runs have used ``max_work`` work units, after
    ``max_restarts`` runs, or at the deadline of ``stop``; the first run always completes.

    Under the "completion" and "last_move" energy horizons the reserve depends on when the
    mission will end, so the runs are repeated for several horizons (:func:`_by_horizons`)."""
    budget = _Budget(seed, max_restarts, max_work, target_completion, stop)
    if ends_at_completion(instance.energy_horizon):
        return _by_horizons(instance, robots, budget)
    return _runs(instance, robots, budget, None)


@dataclass(frozen=True)
class _Budget:
    """What bounds the runs of one construction (see :func:`construct`)."""

    seed: int
    max_restarts: int
    max_work: int | None
    target_completion: int | None
    stop: Stopper | None


def _runs(
    instance: Instance,
    robots: int | tuple[Robot, ...],
    budget: _Budget,
    horizon: int | None,
) -> Constructed:
    max_restarts, max_work = budget.max_restarts, budget.max_work
    target_completion, stop = budget.target_completion, budget.stop
    rng = random.Random(budget.seed)
    best: Constructed | None = None
    work = runs = 0
    for attempt in range(max(1, max_restarts)):
        if attempt and stop is not None and stop.expired():
            break
        run = greedy_once(
            instance,
            robots,
            rng,
            stop_at_target=True,
            cheapest_first=attempt % 2 == 1,
            stop=stop,
            horizon=horizon,
        )
        work += run.work
        runs += 1
        if best is None or _better(run, best):
            best = run
        if (
            best.reached_target
            and target_completion is not None
            and best.completion_epochs <= target_completion
        ):
            break
        if max_work is not None and work >= max_work:
            break
    assert best is not None
    return Constructed(
        best.paths, best.explored_by_instant, best.reached_target, best.completion_epochs, work, runs
    )


HORIZON_GROWTH = 1.1
"""Ratio of two successive shortened horizons probed when the full one does not reach K."""


def _by_horizons(instance: Instance, robots: int | tuple[Robot, ...], budget: _Budget) -> Constructed:
    """The mission ends at completion ("completion", "last_move"): a plan that meets K at tau
    pays the fixed draw to tau at most, so a run that keeps the draw in reserve only to a
    shorter horizon H (and stops there) is a plan when it meets K by H - 1, and it has more
    energy to explore with.

    1. The runs of one construction over the whole horizon (under "last_move", with no reserve).
    2. If they do not meet K: one run of each ranking per horizon H, from the counting lower
       bound on completion up by ``HORIZON_GROWTH`` to t_N, until one meets K; the runs of one
       construction there.
    3. While the best plan completes at tau above the lower bound: the runs of one
       construction at H = tau + 1, kept if they complete earlier.
    The work limit of one construction is shared: half for step 1, then half of what is left
    for each construction of steps 2 and 3, which end when it is spent (the probes of step 2
    count against it too). Everything is counted in work units, so a seed gives the same plan
    anywhere."""
    n = instance.instants
    total = _Totals()
    target_completion, stop = budget.target_completion, budget.stop
    limit = budget.max_work

    def left() -> int | None:
        return None if limit is None else limit - total.work

    def spent() -> bool:
        remaining = left()
        return (remaining is not None and remaining <= 0) or (stop is not None and stop.expired())

    def at(horizon: int | None, restarts: int = budget.max_restarts, share: float = 0.5) -> Constructed:
        remaining = left()
        work = None if remaining is None else max(1, int(remaining * share))
        limits = dataclasses.replace(budget, max_restarts=restarts, max_work=work)
        run = _runs(instance, robots, limits, horizon)
        total.add(run)
        return run

    best = at(None)
    if not best.reached_target:
        horizon = (target_completion or 0) + 1
        while 1 < horizon < n and not spent():
            probe = at(horizon, restarts=2, share=1.0)
            if probe.reached_target:
                full = at(horizon)
                best = full if _better(full, probe) else probe
                break
            horizon = max(horizon + 1, math.ceil(horizon * HORIZON_GROWTH))
    # Each step completes strictly earlier than the one before (or ends the descent).
    while best.reached_target and not spent():
        if target_completion is not None and best.completion_epochs <= target_completion:
            break
        run = at(best.completion_epochs + 1)
        if not _better(run, best):
            break
        best = run
    return dataclasses.replace(best, work=total.work, runs=total.runs)


@dataclass
class _Totals:
    work: int = 0
    runs: int = 0

    def add(self, run: Constructed) -> None:
        self.work += run.work
        self.runs += run.runs


def _better(a: Constructed, b: Constructed) -> bool:
    if a.reached_target != b.reached_target:
        return a.reached_target
    if a.reached_target:
        return a.completion_epochs < b.completion_epochs
    return a.explored_by_instant[-1] > b.explored_by_instant[-1]
