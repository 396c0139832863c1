"""A constructive plan: randomised greedy exploration with energy checked at every move.

It gives a feasible plan (an upper bound on completion) quickly. When its completion equals the
counting lower bound of :mod:`app.planner.bounds`, the plan is optimal without any MILP.

Rules of one transition t -> t+1, robots in a random order:
- a robot enters an unexplored neighbour nobody else has claimed this transition, if it can
  afford it and still pay the fixed draw of every later transition; among several it prefers the
  one with the fewest unexplored neighbours (Warnsdorff's rule: do not strand cells), then the
  cheaper move, then chance;
- otherwise it walks one step along a shortest path toward the nearest unexplored cell that no
  other robot is heading for, if it can afford the motion;
- otherwise it stays.
Once K cells are explored every robot stays: the rest of the horizon costs only the fixed draw.
"""

from __future__ import annotations

import random
import time
from collections import deque
from dataclasses import dataclass

from app.planner.instance import Instance

_TOL = 1e-9


@dataclass(frozen=True)
class Constructed:
    paths: list[list[int]]
    explored_by_instant: list[int]
    reached_target: bool
    completion_epochs: int
    """Instants with fewer than K cells explored (N when K is never reached)."""


def _nearest_target(
    instance: Instance, source: int, explored: list[bool], taken: set[int]
) -> list[int] | None:
    """Shortest path (excluding ``source``) to the nearest unexplored cell not in ``taken``."""
    neighbours = instance.grid.neighbours
    parent = {source: source}
    queue = deque([source])
    while queue:
        c = queue.popleft()
        for j in neighbours[c]:
            if j in parent:
                continue
            parent[j] = c
            if not explored[j] and j not in taken:
                path = [j]
                while parent[path[-1]] != source:
                    path.append(parent[path[-1]])
                path.reverse()
                return path
            queue.append(j)
    return None


def greedy_once(
    instance: Instance,
    robots: int,
    rng: random.Random,
    stop_at_target: bool,
    cheapest_first: bool = False,
) -> Constructed:
    """One randomised greedy run; ``cheapest_first`` ranks moves by energy before Warnsdorff's
    rule (for when batteries bind)."""
    grid = instance.grid
    energy = instance.energy
    n = instance.instants
    k = instance.required_cells
    neighbours = grid.neighbours
    explored = [False] * grid.free_count
    explored[instance.start] = True
    count = 1
    unexplored_nbrs = [sum(1 for j in neighbours[c] if not explored[j]) for c in range(grid.free_count)]
    positions = [instance.start] * robots
    battery = [energy.battery_j] * robots
    paths = [[instance.start] for _ in range(robots)]
    counts = [1]
    routes: dict[int, list[int]] = {}
    order = list(range(robots))
    for t in range(n - 1):
        remaining_after = n - 2 - t
        reserve = energy.fixed_j * remaining_after - _TOL
        entered: list[int] = []
        if not (stop_at_target and count >= k):
            rng.shuffle(order)
            claimed: set[int] = set()
            targets = {routes[r][-1] for r in routes}
            for r in order:
                c = positions[r]
                budget = battery[r] - energy.fixed_j - reserve
                best: tuple[float, float, float, int] | None = None
                for j in neighbours[c]:
                    if explored[j] or j in claimed:
                        continue
                    cost = energy.move_j(grid, c, j) + energy.explore_j[j]
                    if cost > budget:
                        continue
                    rank: tuple[float, float] = (
                        (cost, unexplored_nbrs[j]) if cheapest_first else (unexplored_nbrs[j], cost)
                    )
                    key = (*rank, rng.random(), j)
                    if best is None or key < best:
                        best = key
                if best is not None:
                    j = best[3]
                    claimed.add(j)
                    routes.pop(r, None)
                    positions[r] = j
                    battery[r] -= energy.fixed_j + energy.move_j(grid, c, j) + energy.explore_j[j]
                    entered.append(j)
                    continue
                route = routes.get(r)
                if route is not None and (explored[route[-1]] or route[-1] in claimed):
                    route = None
                if route is None:
                    taken = targets | claimed
                    route = _nearest_target(instance, c, explored, taken)
                    if route is None:
                        route = _nearest_target(instance, c, explored, claimed)
                j = route[0] if route else c
                move = energy.move_j(grid, c, j)
                if j != c and not explored[j]:
                    move += energy.explore_j[j]
                    if j in claimed:
                        j, move = c, 0.0
                if j != c and move <= budget:
                    positions[r] = j
                    battery[r] -= energy.fixed_j + move
                    if not explored[j]:
                        claimed.add(j)
                        entered.append(j)
                    rest = route[1:] if route else []
                    if rest:
                        routes[r] = rest
                        targets.add(rest[-1])
                    else:
                        routes.pop(r, None)
                else:
                    routes.pop(r, None)
                    battery[r] -= energy.fixed_j
        else:
            for r in range(robots):
                battery[r] -= energy.fixed_j
        for j in entered:
            if not explored[j]:
                explored[j] = True
                count += 1
                for q in neighbours[j]:
                    unexplored_nbrs[q] -= 1
        for r in range(robots):
            paths[r].append(positions[r])
        counts.append(count)
    reached = counts[-1] >= k
    completion = sum(1 for x in counts if x < k)
    return Constructed(paths, counts, reached, completion)


def construct(
    instance: Instance,
    robots: int,
    *,
    seed: int = 0,
    time_budget_s: float = 2.0,
    max_restarts: int = 64,
    target_completion: int | None = None,
) -> Constructed:
    """Best of several randomised greedy runs: reaches K earliest, else explores the most.

    Stops early when a run reaches ``target_completion`` (the counting lower bound)."""
    rng = random.Random(seed)
    started = time.perf_counter()
    best: Constructed | None = None
    for attempt in range(max_restarts):
        run = greedy_once(instance, robots, rng, stop_at_target=True, cheapest_first=attempt % 2 == 1)
        if best is None or _better(run, best):
            best = run
        if (
            best.reached_target
            and target_completion is not None
            and best.completion_epochs <= target_completion
        ):
            break
        if attempt and time.perf_counter() - started > time_budget_s:
            break
    assert best is not None
    return best


def _better(a: Constructed, b: Constructed) -> bool:
    if a.reached_target != b.reached_target:
        return a.reached_target
    if a.reached_target:
        return a.completion_epochs < b.completion_epochs
    return a.explored_by_instant[-1] > b.explored_by_instant[-1]
