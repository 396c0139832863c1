"""Counting bounds, with numbers derived by hand."""

from __future__ import annotations

from typing import Any

from app.planner import parse_scenario
from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import build_instance
from tests.planner.conftest import load_example


def _bound(data: dict[str, Any]):  # type: ignore[no-untyped-def]
    instance = build_instance(parse_scenario(data))
    return instance, exploration_bound(instance)


def test_quadruped_500_energy_bound() -> None:
    # epoch 100 s; fixed (15.77 + 80.33) * 100 = 9610 J on 17 transitions = 163,370 J;
    # left 186,630 J; an exploring move costs at least 10,886 + (76.09 + 16.72) * 100 = 20,167 J,
    # so 9 moves (181,503 J) fit and 10 (201,670 J) do not.
    instance, bound = _bound(load_example("paper-500x500-quadruped"))
    assert bound.exploring_moves_per_robot == 9
    assert bound.max_explored(1, 17) == 10
    assert bound.max_explored(2, 17) == 19
    assert bound.completion_lower_bound(2, 18) == 9
    assert instance.required_cells == 18


def test_wheeled_500_is_capped_by_time_not_energy() -> None:
    # fixed 429 J x 17 = 7,293 J; an exploring move >= 740 + 1,695 = 2,435 J; 64,707 / 2,435 = 26.6,
    # more than the 17 transitions of the horizon.
    _, bound = _bound(load_example("paper-500x500-wheeled"))
    assert bound.exploring_moves_per_robot == 17
    assert bound.max_explored(1, 17) == 18
    assert bound.completion_lower_bound(1, 18) == 17


def test_reach_bound_in_a_corridor(base_scenario: dict[str, Any]) -> None:
    # 3 x 3 grid with the middle column blocked at rows 0 and 1: from (0, 0) the right column is
    # reached only through (1, 2), i.e. cells at distances 0,1,1,2,2(1,2 via (0,1)),3,3,4.
    base_scenario["blocked_cells"] = [[1, 0], [1, 1]]
    base_scenario["target_response_time_s"] = 100
    instance, bound = _bound(base_scenario)
    assert sorted(instance.distance) == [0, 1, 2, 2, 3, 3, 4]
    assert bound.reach_by_instant[:6] == [1, 2, 4, 6, 7, 7]


def test_battery_too_small_for_the_horizon(base_scenario: dict[str, Any]) -> None:
    base_scenario["fleet"]["profile"] = {
        "name": "weak",
        "rx_w": 1.0,
        "tx_w": 1.0,
        "sensing_w": 1.0,
        "idle_w": 1.0,
        "motion_w_at_mps": [[1.0, 1.0]],
        "battery_j": 59.0,  # fixed draw 2 W x 10 s x 3 transitions = 60 J
        "max_speed_mps": 1.0,
    }
    _, bound = _bound(base_scenario)
    assert not bound.survives_horizon
    assert bound.max_explored(5, 3) == 0


def test_base_station_makes_far_cells_expensive(base_scenario: dict[str, Any]) -> None:
    # tiny profile, epoch 10 s, 4 instants: fixed 20 J x 3 = 60 J of 160 J, 100 J left.
    # Explore cost (3 + tx(d)) * 10 + move 20 J; tx = 1 * (max(d, 10) / 10)^2 with d0 = 10 m.
    # Cells (1,0) and (0,1): centre 15.81 m away -> tx 2.5 W -> sensing 55 J, with the move 75 J;
    # (1,1): 21.21 m -> tx 4.5 W -> 75 J + 20 J. Two exploring moves cost >= 150 J > 100 J.
    base_scenario["fleet"]["profile"] = {
        "name": "tiny",
        "rx_w": 1.0,
        "tx_w": 1.0,
        "sensing_w": 3.0,
        "idle_w": 1.0,
        "motion_w_at_mps": [[1.0, 2.0]],
        "battery_j": 160.0,
        "max_speed_mps": 2.0,
    }
    base_scenario["base_station"] = {"x_m": 0, "y_m": 0, "reference_distance_m": 10}
    instance, bound = _bound(base_scenario)
    assert instance.energy.explore_j[instance.grid.index[(1, 0)]] == 55.0
    assert bound.exploring_moves_per_robot == 1
