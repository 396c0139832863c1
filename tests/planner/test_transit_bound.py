"""The transit bound (app.planner.compile.bounds): numbers derived by hand, and validity against
the exhaustive oracle on tiny instances where it is stronger than the energy bound alone."""

from __future__ import annotations

import random
from typing import Any

import pytest

from app.planner import parse_scenario
from app.planner.compile.bounds import ExplorationBound, exploration_bound
from app.planner.compile.instance import build_instance
from tests.planner.oracle import build_spec, max_explored_cells, min_completion_epochs


def profile(battery_j: float, motion_w: float, sensing_w: float) -> dict[str, Any]:
    """Epochs of 1 s: fixed 0.2 J, a straight move ``motion_w`` J, entering an unexplored cell
    ``sensing_w + 0.1`` J."""
    return {
        "name": "hand",
        "rx_w": 0.1,
        "tx_w": 0.1,
        "sensing_w": sensing_w,
        "idle_w": 0.1,
        "motion_w_at_mps": [[1.0, motion_w]],
        "battery_j": battery_j,
        "max_speed_mps": 2.0,
    }


def corner(
    cols: int, rows: int, instants: int, battery_j: float, robots: int, **extra: Any
) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "transit",
        "area": {"width_m": cols, "height_m": rows},
        "cell_size_m": 1,
        "speed_mps": 1,
        "start": {"x_m": 0.5, "y_m": 0.5},
        "exploration_rate": 1.0,
        "target_response_time_s": instants,
        "fleet": {"profile": profile(battery_j, 10.0, 29.9), "available": robots},
    }
    data.update(extra)
    return data


def _bound(data: dict[str, Any]) -> tuple[int, int, ExplorationBound]:
    instance = build_instance(parse_scenario(data))
    return instance.instants, instance.required_cells, exploration_bound(instance)


def test_hand_derived_corner() -> None:
    # 6 x 6 cells, 8-connected, start in the corner: 3 cells at distance 1, 5 at distance 2.
    # 20 instants: fixed 0.2 J x 19 = 3.8 J; battery 163.8 J leaves 160 J. An exploring straight
    # move costs 10 + 30 = 40 J: e(1) = 4. After one transit move (10 J): e(2) = floor(150 / 40) = 3.
    n, _, bound = _bound(corner(6, 6, 20, 163.8, 5))
    assert n == 20
    assert bound.at_distance[:3] == [1, 3, 5]
    assert bound.exploring_moves_per_robot == 4
    # Five robots: three can be the explorers of a distance-1 cell, the other two start at 2.
    assert bound.first_distances(5) == [1, 1, 1, 2, 2]
    # U(19) = 1 + (3 x 4 + 2 x 3) = 19 (the tails C(f) are larger); the energy bound alone says
    # 1 + 5 x 4 = 21.
    assert bound.transit_bound(5, 19) == 19
    assert bound.energy_caps[2] == 3
    assert bound.max_explored(5, 19) == 19
    # Three robots fit at distance 1: no transit, the energy bound 1 + 3 x 4 = 13.
    assert bound.first_distances(3) == [1, 1, 1]
    assert bound.max_explored(3, 19) == 13
    # Early on the time caps: by t = 2 robot i has at most 2 - g_i + 1 cells, so
    # 1 + (2 + 2 + 2 + 1 + 1) = 9 = the 9 cells within 2 moves.
    assert bound.max_explored(5, 2) == 9


def test_hand_derived_pocket() -> None:
    # A 1-cell-wide entrance (4-connected): start (0, 0), the only free cell next to it (1, 0),
    # then the 3 x 3 room of columns 2-4. Distances 1: one cell, 2: (2, 0); so the second robot's
    # first cell is at distance >= 2 and it pays one transit move.
    blocked = [[0, 1], [0, 2], [1, 1], [1, 2]]
    data = corner(5, 3, 12, 0.2 * 11 + 160, 2, connectivity=4, blocked_cells=blocked)
    n, k, bound = _bound(data)
    assert (n, k) == (12, 11)
    assert bound.first_distances(2) == [1, 2]
    # e(1) = 4 (160 / 40), e(2) = floor(150 / 40) = 3: 1 + 4 + 3 = 8, not 1 + 2 x 4 = 9.
    assert bound.max_explored(2, n - 1) == 8


def _random_case(seed: int) -> dict[str, Any]:
    """Tiny grids, mostly with a corner start and 4 neighbours, batteries for 1-3 exploring
    moves with little to spare: where a third robot has to cross an explored cell first."""
    rng = random.Random(seed)
    cols, rows = rng.choice([(3, 3), (4, 2), (4, 3), (3, 2), (5, 2)])
    cells = [(c, r) for r in range(rows) for c in range(cols)]
    start = rng.choice([(0, 0), (cols - 1, 0)]) if rng.random() < 0.7 else rng.choice(cells)
    blocked = [[c, r] for c, r in cells if (c, r) != start and rng.random() < 0.15]
    instants = rng.randint(3, 6)
    moves = rng.choice([1, 2, 2, 3])
    battery = 0.2 * (instants - 1) + moves * 40 + rng.choice([0.0, 5.0, 20.0, 39.9])
    return {
        "name": f"transit-{seed}",
        "area": {"width_m": cols, "height_m": rows},
        "cell_size_m": 1,
        "speed_mps": 1,
        "start": {"x_m": start[0] + 0.5, "y_m": start[1] + 0.5},
        "blocked_cells": blocked,
        "connectivity": rng.choice([4, 4, 8]),
        "exploration_rate": 1.0,
        "target_response_time_s": instants,
        "fleet": {"profile": profile(battery, 10.0, 29.9), "available": 3},
    }


SEEDS = list(range(36))


@pytest.mark.parametrize("seed", SEEDS)
def test_transit_bound_never_below_the_oracle(seed: int) -> None:
    data = _random_case(seed)
    n, _, bound = _bound(data)
    spec = build_spec(data)
    for robots in (1, 2, 3):
        best = max_explored_cells(spec, robots)
        assert bound.max_explored(robots, n - 1) >= best, f"R={robots}: {data}"
        optimum = min_completion_epochs(data, robots)
        lower = bound.completion_lower_bound(robots, bound.max_explored(robots, n - 1))
        assert lower is not None
        if optimum is not None:
            assert (bound.completion_lower_bound(robots, spec.required_cells) or 0) <= optimum, data


def test_the_random_cases_exercise_the_transit_bound() -> None:
    """The validity test above means something only if transit makes the bound smaller there."""
    stronger = 0
    for seed in SEEDS:
        n, _, bound = _bound(_random_case(seed))
        for robots in (2, 3):
            m = bound.exploring_moves_per_robot
            plain = min(bound.reach_by_instant[n - 1], 1 + robots * min(n - 1, m))
            stronger += bound.max_explored(robots, n - 1) < plain
    assert stronger >= 5
