"""Re-planning a fleet's routes as a prize-collecting vehicle-routing problem (PyVRP).

Where batteries bind and time does not (issue 20's tight fleets: quadrupeds that can pay for
about 88 cells each, with 180 instants to do it in), a plan is good when its robots waste no
energy: few diagonal moves, few moves into cells already explored. That is a routing question,
and PyVRP's iterated local search answers it far better than re-routing one robot at a time
(:mod:`app.planner.heuristics.improve`). So the plan is translated, routed, and translated back:

**The routing model** (:func:`_routing_data`), in decijoules, rounded so that it never charges
less than eq. 8 does (:mod:`app.planner.compile.energy`):

- a client per free cell not explored at the start, optional, with the same large prize
  (``PRIZE``): PyVRP maximises the cells visited first, then saves energy;
- a depot per start cell, and a vehicle type per start cell and battery, as many vehicles as
  robots start there; routes are open (an edge to a depot costs 0);
- the distance of edge (i, j) is the energy of reaching j from i and exploring it, without the
  fixed draw: the cheapest motion over free cells (P_motion * epoch_s per side move, sqrt(2)
  times that per diagonal one), rounded up, plus (P_SEN + P_TX(j)) * epoch_s, rounded up.
  Edges between clients are computed up to ``JUMP_MOVES`` side moves of motion; longer ones are
  missing (PyVRP's large value), edges from a depot to every cell are computed;
- each vehicle's ``max_distance`` is its battery less the fixed draw of the N - 1 transitions
  (eq. 8 under the paper's "trt" horizon), rounded down.

The plan given is the initial solution: each robot's route is the cells it explores first, in
order (:func:`_routes_of`).

**What the model does not see**, and the schedule (:func:`_schedule`) takes care of:

- time: a route's cells are visited in order, at most one move per epoch, within the horizon;
- the cells passed between two clients, charged as motion only (explored when passed). Before a
  cell that another route explores, the robot waits until it is explored (at most
  ``PATIENCE_EPOCHS`` epochs at a time; after that it goes, and explores it at its cost); a cell
  no route explores is explored on the way.

The schedule moves a robot only while its battery still pays the move and the fixed draw of every
later transition (as the constructive plan does), so every plan it returns holds its batteries;
the replay (:class:`app.planner.compile.solution.Solution`) checks that and decides whether the
plan is kept. PyVRP runs for a number of iterations with a seed, so the same input gives the
same plan on any machine; a deadline (the caller's) can only end it sooner.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import pyvrp
from pyvrp.search import NeighbourhoodParams
from pyvrp.stop import MaxIterations, MaxRuntime, MultipleCriteria, StoppingCriterion

from app.planner.compile.energy import EnergyModel, battery_tolerance_j
from app.planner.compile.grid import Grid
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import Solution
from app.planner.compile.starts import assign_starts
from app.planner.types.stopping import Stopper

DECIJOULES_PER_J = 10
"""The routing model's integer unit of energy."""
PRIZE = 10**7
"""Prize of one cell explored [decijoules]: above the energy of any route, so that one more cell
always beats any saving of energy."""
JUMP_MOVES = 6
"""Edges between two clients are computed up to this many side moves' worth of motion."""
MISSING = 1 << 44
"""The distance of an edge not computed (PyVRP's own default for a missing edge)."""
NEIGHBOURS = 16
"""PyVRP's granular neighbourhood: the nearest clients each one is tried next to (its default is
50). On a grid the useful ones are near: measured on issue 20's case (60,000 iterations from the
same plan), 16 gave 1,569 cells at 0.6 ms an iteration and 50 gave 1,566 at 1 ms (that run had
other work beside it, so the times compare loosely)."""
PATIENCE_EPOCHS = 10
"""Epochs a robot waits before a cell another route explores, before it goes on regardless.
Measured on issue 20's case (19 quadrupeds): 3, 10 and 30 give the same plan."""


@dataclass(frozen=True)
class Routed:
    solution: Solution
    """The routed and scheduled plan (its batteries hold; it may explore fewer cells than the
    plan given: the caller compares)."""
    iterations: int
    """PyVRP iterations run."""
    cells_routed: int
    """Cells the routing model's best solution visits (before the schedule)."""


def routing_applies(instance: Instance, team: tuple[Robot, ...], max_cells: int) -> bool:
    """Whether :func:`route` can plan for ``team``: robots of one kind (one energy model),
    the paper's "trt" energy horizon (a fixed draw to t_N, known before the plan), no robots
    in the field (a replan), and at most ``max_cells`` free cells (the distance matrix holds
    (cells + 1)^2 integers)."""
    if not team or instance.energy_horizon != "trt" or instance.replanning or instance.field:
        return False
    if len({robot.kind for robot in team}) != 1:
        return False
    return instance.grid.free_count <= max_cells


def route(
    instance: Instance,
    team: tuple[Robot, ...],
    paths: list[list[int]],
    *,
    iterations: int,
    seed: int,
    stop: Stopper | None = None,
    time_share: float = 1.0,
) -> Routed:
    """The plan ``paths`` of ``team`` (its batteries hold), routed by PyVRP for ``iterations``
    iterations from its own routes and scheduled again (see the module docstring). With a
    deadline in ``stop``, PyVRP also stops after ``time_share`` of the time left to it (so that
    work after this step keeps the rest). Call it only where :func:`routing_applies`."""
    energy = instance.kinds[team[0].kind].energy
    starts = assign_starts(instance, team)
    model = _routing_data(instance, team, starts, energy)
    initial = _initial_solution(model, _routes_of(instance, paths))
    criterion: StoppingCriterion = MaxIterations(iterations)
    remaining = stop.remaining_s() if stop is not None else None
    if remaining is not None:
        criterion = MultipleCriteria([MaxIterations(iterations), MaxRuntime(remaining * time_share)])
    params = pyvrp.SolveParams(neighbourhood=NeighbourhoodParams(num_neighbours=NEIGHBOURS))
    result = pyvrp.solve(
        model.data,
        stop=criterion,
        seed=seed,
        collect_stats=False,
        display=False,
        params=params,
        initial_solution=initial,
    )
    routes = model.robot_routes(result.best)
    scheduled = _schedule(instance, energy, team, starts, routes)
    solution = Solution.replayed(instance, scheduled, team)
    return Routed(solution, result.num_iterations, result.best.num_clients())


@dataclass(frozen=True)
class _Model:
    data: pyvrp.ProblemData
    clients: list[int]
    """The cell of each client (PyVRP's client index -> cell)."""
    client_of: dict[int, int]
    robots_of_type: list[list[int]]
    """The robots (indices into the team) of each vehicle type."""
    type_of_robot: list[int]

    def robot_routes(self, best: pyvrp.Solution) -> list[list[int]]:
        """The cells each robot explores, in order, in PyVRP's solution ``best``."""
        routes: list[list[int]] = [[] for _ in self.type_of_robot]
        taken = [0] * len(self.robots_of_type)
        for r in best.routes():
            vehicle_type = r.vehicle_type()
            robot = self.robots_of_type[vehicle_type][taken[vehicle_type]]
            taken[vehicle_type] += 1
            routes[robot] = [self.clients[a.idx] for a in r.schedule() if a.is_client()]
        return routes


def _cheapest_motion_j(
    grid: Grid, energy: EnergyModel, source: int, limit_j: float = math.inf, target: int | None = None
) -> tuple[dict[int, float], dict[int, int]]:
    """The cheapest motion energy [J] from ``source`` to every cell within ``limit_j`` (or until
    ``target`` is settled), by Dijkstra over free cells with side and diagonal moves charged as
    eq. 8 charges them, and each cell's predecessor on such a path."""
    best = {source: 0.0}
    parent = {source: source}
    heap = [(0.0, source)]
    while heap:
        d, c = heapq.heappop(heap)
        if c == target:
            break
        if d > best[c]:
            continue
        for j in grid.neighbours[c]:
            nd = d + energy.move_j(grid, c, j)
            if nd <= limit_j and nd < best.get(j, math.inf):
                best[j] = nd
                parent[j] = c
                heapq.heappush(heap, (nd, j))
    return best, parent


def _cheapest_path(grid: Grid, energy: EnergyModel, source: int, target: int) -> list[int]:
    """The cells after ``source`` on a cheapest path to ``target`` (both free and connected)."""
    _, parent = _cheapest_motion_j(grid, energy, source, target=target)
    path = [target]
    while path[-1] != source:
        path.append(parent[path[-1]])
    path.reverse()
    return path[1:]


def _decijoules_up(value_j: float) -> int:
    return math.ceil(value_j * DECIJOULES_PER_J - 1e-9)


def _routing_data(
    instance: Instance, team: tuple[Robot, ...], starts: list[int], energy: EnergyModel
) -> _Model:
    grid = instance.grid
    depots = list(dict.fromkeys(starts))
    skip = set(depots) | set(instance.explored_at_start)
    clients = [c for c in range(grid.free_count) if c not in skip]
    client_of = {c: k for k, c in enumerate(clients)}
    locations = len(depots) + len(clients)
    index = {c: i for i, c in enumerate(depots)} | {c: len(depots) + k for k, c in enumerate(clients)}
    explore_dj = [_decijoules_up(x) for x in energy.explore_j]
    distance = np.full((locations, locations), MISSING, dtype=np.int64)
    np.fill_diagonal(distance, 0)
    for source in (*depots, *clients):
        limit = math.inf if source in depots else JUMP_MOVES * energy.move_straight_j + 1e-6
        reached, _ = _cheapest_motion_j(grid, energy, source, limit)
        row = index[source]
        for c, motion_j in reached.items():
            k = client_of.get(c)
            if k is not None and c != source:
                distance[row, len(depots) + k] = _decijoules_up(motion_j) + explore_dj[c]
    distance[:, : len(depots)] = 0  # open routes: ending anywhere costs nothing
    groups: dict[tuple[int, float], list[int]] = {}
    for r, robot in enumerate(team):
        groups.setdefault((starts[r], robot.battery_j), []).append(r)
    fixed_j = energy.fixed_j * (instance.instants - 1)
    vehicle_types = []
    robots_of_type: list[list[int]] = []
    type_of_robot = [0] * len(team)
    for (start, battery_j), robots in groups.items():
        budget = max(0, math.floor((battery_j - fixed_j) * DECIJOULES_PER_J))
        depot = depots.index(start)
        vehicle_types.append(
            pyvrp.VehicleType(len(robots), start_depot=depot, end_depot=depot, max_distance=budget)
        )
        for r in robots:
            type_of_robot[r] = len(robots_of_type)
        robots_of_type.append(robots)
    cells = [*depots, *clients]
    data = pyvrp.ProblemData(
        [pyvrp.Location(*grid.cells[c]) for c in cells],
        [pyvrp.Client(location=len(depots) + k, prize=PRIZE, required=False) for k in range(len(clients))],
        [pyvrp.Depot(location=i) for i in range(len(depots))],
        vehicle_types,
        [cast(Any, distance)],  # PyVRP's stubs declare ndarray[int]: a shape type numpy does not use
        [cast(Any, np.zeros_like(distance))],
    )
    return _Model(data, clients, client_of, robots_of_type, type_of_robot)


def _routes_of(instance: Instance, paths: list[list[int]]) -> list[list[int]]:
    """The cells each robot of ``paths`` explores first, in order (a cell two robots enter at
    the same transition goes to the first of them)."""
    seen = set(instance.explored_at_start)
    for path in paths:
        seen.add(path[0])
    routes: list[list[int]] = [[] for _ in paths]
    for t in range(1, len(paths[0]) if paths else 0):
        entered: set[int] = set()
        for r, path in enumerate(paths):
            c = path[t]
            if c not in seen and c not in entered:
                entered.add(c)
                routes[r].append(c)
        seen |= entered
    return routes


def _initial_solution(model: _Model, routes: list[list[int]]) -> pyvrp.Solution:
    """The plan's routes as a PyVRP solution (each robot's route on its vehicle type)."""
    vrp_routes = [
        pyvrp.Route(model.data, [model.client_of[c] for c in cells], model.type_of_robot[r])
        for r, cells in enumerate(routes)
        if cells
    ]
    return pyvrp.Solution(model.data, vrp_routes)


def _schedule(
    instance: Instance,
    energy: EnergyModel,
    team: tuple[Robot, ...],
    starts: list[int],
    routes: Sequence[list[int]],
) -> list[list[int]]:
    """Paths that visit each robot's route in order, one move per epoch, robots in team order
    at each transition (see the module docstring for the waits and the energy reserve)."""
    grid = instance.grid
    n = instance.instants
    owner = {c: r for r, cells in enumerate(routes) for c in cells}
    legs: list[list[tuple[int, bool]]] = []
    for r, cells in enumerate(routes):
        leg: list[tuple[int, bool]] = []
        at = starts[r]
        for c in cells:
            leg.extend((x, x == c) for x in _cheapest_path(grid, energy, at, c))
            at = c
        legs.append(leg)
    explored = [False] * grid.free_count
    for c in (*starts, *instance.explored_at_start):
        explored[c] = True
    position = list(starts)
    battery = [robot.battery_j for robot in team]
    step = [0] * len(team)
    waited = [0] * len(team)
    stopped = [False] * len(team)
    paths = [[c] for c in starts]
    tolerance = battery_tolerance_j(energy)
    for t in range(n - 1):
        claimed: set[int] = set()
        reserve_j = energy.fixed_j * max(0, n - 2 - t) - tolerance
        for r in range(len(team)):
            moved = False
            if not stopped[r] and step[r] < len(legs[r]):
                x, own = legs[r][step[r]]
                fresh = not explored[x]
                patient = fresh and not own and x in owner and waited[r] < PATIENCE_EPOCHS
                ready = x not in claimed and not patient
                if ready:
                    cost = energy.transition_j(grid, position[r], x, fresh)
                    if battery[r] - cost >= reserve_j:
                        battery[r] -= cost
                        position[r] = x
                        step[r] += 1
                        waited[r] = 0
                        moved = True
                        if fresh:
                            claimed.add(x)
                    else:
                        stopped[r] = True
                else:
                    waited[r] += 1
            if not moved:
                battery[r] -= energy.fixed_j
            paths[r].append(position[r])
        for x in claimed:
            explored[x] = True
    return paths
