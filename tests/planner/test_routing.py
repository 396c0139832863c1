"""The routing step (app/planner/heuristics/routing.py): its model charges eq. 8's energy and never
less, its schedule waits for cells other routes explore and keeps every battery, and in the
fleet search it gives a plan to the tight fleet that re-routing alone leaves short of K.

The fleet cases are energy-bound grids (quadruped powers, a battery that pays for 30 cells after
the fixed draw of the whole horizon, 10 % obstacles, launched from a corner). Their known answer
is the counting lower bound on the fleet, 9 robots: a plan of 9 robots is then proven minimal."""

from __future__ import annotations

import math
import random
from typing import Any

import pytest

from app.planner import parse_scenario, plan_mission
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.solution import Solution
from app.planner.heuristics import routing
from app.planner.heuristics.greedy import construct
from app.planner.heuristics.routing import MISSING, route, routing_applies
from app.planner.types.limits import PlannerLimits
from bench.frontier_cases import random_blocked
from bench.frontier_cases import scenario as frontier_scenario
from tests.planner.invariants import check_plan, check_trials_monotone

_QUADRUPED_POWERS: dict[str, Any] = {
    "rx_w": 15.77,
    "tx_w": 16.72,
    "sensing_w": 76.09,
    "idle_w": 80.33,
    "motion_w_at_mps": [[0.5, 53.26], [1.0, 108.86], [2.0, 211.22]],
    "max_speed_mps": 3.5,
}


def _profile(instants: int, cells: int) -> dict[str, Any]:
    """Quadruped powers with a battery that pays the fixed draw of every transition and then
    ``cells`` side moves into unexplored cells (2016.7 J each at 10 s epochs)."""
    fixed_j = (15.77 + 80.33) * 10
    side_explore_j = (108.86 + 76.09 + 16.72) * 10
    battery_j = fixed_j * (instants - 1) + cells * side_explore_j
    return {"name": "q-small", **_QUADRUPED_POWERS, "battery_j": battery_j}


def _corridor(cells: int, instants: int, connectivity: int = 4, rows: int = 1) -> Instance:
    doc = {
        "name": "corridor",
        "area": {"width_m": 10 * cells, "height_m": 10 * rows},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "connectivity": connectivity,
        "exploration_rate": 1.0,
        "target_response_time_s": 10 * instants,
        "fleet": {"profile": "quadruped", "available": 2},
    }
    return build_instance(parse_scenario(doc))


def _tight(available: int) -> dict[str, Any]:
    rng = random.Random(1)
    return frontier_scenario(
        "tight-20x20",
        20,
        20,
        instants=80,
        start=(0, 0),
        blocked=random_blocked(20, 20, 0.1, (0, 0), rng),
        profile=_profile(80, 30),
        exploration_rate=0.7,
        available=available,
    )


_LIMITS: dict[str, Any] = {"improve_work": 3_000_000}


def test_the_model_charges_eq8_energy_without_the_fixed_draw_rounded_up() -> None:
    instance = _corridor(4, 10, connectivity=8, rows=3)
    grid = instance.grid
    energy = instance.kinds[0].energy
    team = instance.robots((2,))
    starts = [grid.index[(0, 0)]] * 2
    model = routing._routing_data(instance, team, starts, energy)
    data = model.data
    matrix = data.distance_matrix(0)
    loc = {c: 1 + k for k, c in enumerate(model.clients)}  # one depot, then the clients

    def up(x: float) -> int:
        return math.ceil(x * 10 - 1e-9)

    a, side, diagonal = grid.index[(1, 1)], grid.index[(2, 1)], grid.index[(2, 2)]
    assert matrix[loc[a], loc[side]] == up(energy.move_straight_j) + up(energy.explore_j[side])
    assert matrix[loc[a], loc[diagonal]] == up(energy.move_diagonal_j) + up(energy.explore_j[diagonal])
    # Never less than eq. 8 charges for the same transition, less its fixed draw.
    assert matrix[loc[a], loc[side]] / 10 >= energy.transition_j(grid, a, side, True) - energy.fixed_j
    # From the depot, two side moves to (2, 0); to a depot, nothing (open routes).
    far = grid.index[(2, 0)]
    assert matrix[0, loc[far]] == up(2 * energy.move_straight_j) + up(energy.explore_j[far])
    assert matrix[loc[far], 0] == 0
    budget = data.vehicle_type(0).max_distance
    assert budget == math.floor((energy.battery_j - energy.fixed_j * (instance.instants - 1)) * 10)
    assert data.vehicle_type(0).num_available == 2
    assert len(model.clients) == grid.free_count - 1  # every cell but the start


def test_edges_between_far_clients_are_missing() -> None:
    instance = _corridor(12, 20)
    grid = instance.grid
    energy = instance.kinds[0].energy
    model = routing._routing_data(instance, instance.robots((1,)), [grid.index[(0, 0)]], energy)
    matrix = model.data.distance_matrix(0)
    loc = {c: 1 + k for k, c in enumerate(model.clients)}
    near = routing.JUMP_MOVES
    assert matrix[loc[grid.index[(1, 0)]], loc[grid.index[(1 + near, 0)]]] < MISSING
    assert matrix[loc[grid.index[(1, 0)]], loc[grid.index[(2 + near, 0)]]] == MISSING
    assert matrix[0, loc[grid.index[(11, 0)]]] < MISSING  # from a depot every cell is reached


def test_the_routes_of_a_plan_are_the_cells_each_robot_explores_first() -> None:
    instance = _corridor(5, 6)
    c = [instance.grid.index[(i, 0)] for i in range(5)]
    paths = [[c[0], c[1], c[2], c[2], c[3], c[3]], [c[0], c[1], c[2], c[3], c[4], c[4]]]
    # Both enter c1 at t = 1: the first robot has it; robot 2 enters c3 first (t = 3).
    assert routing._routes_of(instance, paths) == [[c[1], c[2]], [c[3], c[4]]]


def test_the_schedule_waits_until_another_route_has_explored_a_cell() -> None:
    instance = _corridor(6, 10)
    grid = instance.grid
    energy = instance.kinds[0].energy
    team = instance.robots((2,))
    c = [grid.index[(i, 0)] for i in range(6)]
    paths = routing._schedule(instance, energy, team, [c[0], c[0]], [[c[1], c[2], c[3]], [c[4], c[5]]])
    assert paths[0] == [c[0], c[1], c[2], c[3], *[c[3]] * 6]
    # Robot 2 passes robot 1's cells one step behind it (each explored when it enters), then
    # explores its own.
    assert paths[1] == [c[0], c[0], c[1], c[2], c[3], c[4], c[5], *[c[5]] * 3]
    plan = Solution.replayed(instance, paths, team)
    assert plan.battery_ok
    assert plan.replay.explored_by_instant[-1] == 6
    # Robot 2 paid sensing only for its two cells.
    motion = energy.move_straight_j * 5
    sensing = energy.explore_j[c[4]] + energy.explore_j[c[5]]
    expected = energy.battery_j - energy.fixed_j * 9 - motion - sensing
    assert plan.replay.battery_j[1][-1] == pytest.approx(expected)


def test_a_cell_no_route_explores_is_explored_on_the_way() -> None:
    instance = _corridor(4, 6)
    energy = instance.kinds[0].energy
    team = instance.robots((2,))
    c = [instance.grid.index[(i, 0)] for i in range(4)]
    paths = routing._schedule(instance, energy, team, [c[0], c[0]], [[], [c[3]]])
    assert paths[1] == [c[0], c[1], c[2], c[3], c[3], c[3]]
    assert paths[0] == [c[0]] * 6
    assert Solution.replayed(instance, paths, team).replay.explored_by_instant[-1] == 4


def test_the_schedule_stops_a_robot_whose_battery_cannot_pay_the_next_move() -> None:
    doc = frontier_scenario(
        "short",
        8,
        1,
        instants=10,
        start=(0, 0),
        blocked=[],
        profile=_profile(10, 3),  # pays for 3 cells after the fixed draw
        exploration_rate=1.0,
        available=1,
        connectivity=4,
    )
    instance = build_instance(parse_scenario(doc))
    team = instance.robots((1,))
    c = [instance.grid.index[(i, 0)] for i in range(8)]
    paths = routing._schedule(instance, instance.kinds[0].energy, team, [c[0]], [c[1:]])
    assert paths[0] == [c[0], c[1], c[2], c[3], *[c[3]] * 6]
    assert Solution.replayed(instance, paths, team).battery_ok


def test_route_keeps_the_batteries_and_is_the_same_for_the_same_input() -> None:
    instance = build_instance(parse_scenario(_tight(10)))
    team = instance.robots((10,))
    built = construct(instance, team, seed=0, max_restarts=4)
    first = route(instance, team, built.paths, iterations=2_000, seed=0)
    again = route(instance, team, built.paths, iterations=2_000, seed=0)
    assert first.solution.battery_ok
    assert first.iterations == 2_000
    assert first.solution.paths == again.solution.paths
    assert first.cells_routed >= len({c for p in built.paths for c in p}) - 1  # routed from the plan


def test_routing_applies_only_where_its_model_is_eq8() -> None:
    instance = build_instance(parse_scenario(_tight(10)))
    team = instance.robots((10,))
    assert routing_applies(instance, team, 4_000)
    assert not routing_applies(instance, team, instance.grid.free_count - 1)  # too many cells
    assert not routing_applies(instance, (), 4_000)
    recalled = build_instance(parse_scenario({**_tight(10), "energy_horizon": "completion"}))
    assert not routing_applies(recalled, recalled.robots((10,)), 4_000)


def test_a_tight_fleet_gets_a_plan_that_re_routing_alone_does_not_find() -> None:
    doc = _tight(9)
    without = plan_mission(parse_scenario(doc), limits=PlannerLimits(**_LIMITS, routing_iterations=0))
    assert without.fleet_size is None  # re-routing alone stays short of K with 9 robots
    plan = plan_mission(parse_scenario(doc), limits=PlannerLimits(**_LIMITS, routing_iterations=10_000))
    assert plan.fleet_size == 9 == plan.fleet_size_lower_bound
    assert plan.fleet_size_proven_minimal
    # Routing is what differs between the two runs; the answer's reason names its last step (here
    # the re-routing toward an earlier completion after it).
    assert "re-routed" in (plan.trials[-1].reason or "")
    check_plan(plan, doc)
    check_trials_monotone(plan)


def test_routing_brings_the_fleet_down_to_its_bound() -> None:
    doc = _tight(40)
    without = plan_mission(parse_scenario(doc), limits=PlannerLimits(**_LIMITS, routing_iterations=0))
    plan = plan_mission(parse_scenario(doc), limits=PlannerLimits(**_LIMITS, routing_iterations=10_000))
    assert without.fleet_size == 10
    assert plan.fleet_size == 9 == plan.fleet_size_lower_bound
    check_plan(plan, doc)
    check_trials_monotone(plan)
