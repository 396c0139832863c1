"""The constructive plan: every greedy run, in both move rankings, is a legal plan whose batteries
(replayed by the energy model) never drop below zero."""

from __future__ import annotations

import itertools
import random

import pytest

from app.planner import parse_scenario
from app.planner.compile.instance import build_instance
from app.planner.compile.solution import replay
from app.planner.heuristics.greedy import construct, greedy_once
from bench.instances import SMALL_BATTERY, grid_scenario

CASES = [
    grid_scenario("open-wheeled", 12, 9, 40, available=6),
    grid_scenario("obstacles-quadruped", 12, 12, 60, profile="quadruped", obstacle_fraction=0.2, seed=3),
    grid_scenario("small-battery", 15, 15, 80, profile=SMALL_BATTERY, obstacle_fraction=0.1, seed=4),
    grid_scenario(
        "40kJ-binding",
        20,
        20,
        150,
        profile={**SMALL_BATTERY, "name": "w40", "battery_j": 15000.0},
        obstacle_fraction=0.15,
        seed=5,
    ),
]


@pytest.mark.parametrize("data", CASES, ids=[c["name"] for c in CASES])
@pytest.mark.parametrize("cheapest_first", [False, True])
def test_every_greedy_run_is_a_legal_energy_feasible_plan(data: dict, cheapest_first: bool) -> None:  # type: ignore[type-arg]
    instance = build_instance(parse_scenario(data))
    grid = instance.grid
    rng = random.Random(7)
    for robots in (1, 3, 6):
        run = greedy_once(instance, robots, rng, stop_at_target=True, cheapest_first=cheapest_first)
        for path in run.paths:
            assert len(path) == instance.instants and path[0] == instance.start
            for a, b in itertools.pairwise(path):
                assert a == b or b in grid.neighbours[a]
        rep = replay(grid, [instance.energy], run.paths)
        assert rep.explored_by_instant == run.explored_by_instant
        assert min(min(series) for series in rep.battery_j) >= -1e-6
        if run.reached_target:
            first = next(t for t, n in enumerate(run.explored_by_instant) if n >= instance.required_cells)
            assert run.completion_epochs == first


def test_construct_stops_at_the_target_completion() -> None:
    instance = build_instance(parse_scenario(grid_scenario("open", 10, 10, 20, available=4)))
    built = construct(instance, 4, target_completion=18)
    # K = 70 of 100 cells: 1 + 4 x 17 = 69 < 70 <= 73, so 18 epochs is the counting bound.
    assert built.reached_target and built.completion_epochs == 18
