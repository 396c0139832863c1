"""Tiny grids whose batteries bind, where branch and bound alone could not decide within a
minute; the exact state search proves them within its default work limit (states, not seconds,
so the answer is the same on a loaded machine). Answers from the independent oracle (helper run,
pinned here and recomputed)."""

from __future__ import annotations

from typing import Any

import pytest

from app.planner import parse_scenario, plan_mission
from tests.planner.budgets import proving
from tests.planner.invariants import check_plan, check_trials_monotone
from tests.planner.oracle import solve_exhaustively

FUZZ473: dict[str, Any] = {
    "name": "fuzz473",
    "area": {"width_m": 30, "height_m": 40},
    "cell_size_m": 10,
    "speed_mps": 1.0,
    "epoch_s": 300,
    "start": {"x_m": 25, "y_m": 15},
    "blocked_cells": [[0, 0], [2, 0], [0, 2]],
    "exploration_rate": 1.0,
    "target_response_time_s": 1800,
    "fleet": {"profile": "quadruped", "available": 3},
    "connectivity": 8,
    "solver": {"time_limit_s": 600},
    "base_station": {"x_m": 0, "y_m": 0, "reference_distance_m": 20},
}
FUZZ350: dict[str, Any] = {
    "name": "fuzz350",
    "area": {"width_m": 30, "height_m": 40},
    "cell_size_m": 10,
    "speed_mps": 1.0,
    "epoch_s": 10,
    "start": {"x_m": 25, "y_m": 5},
    "exploration_rate": 0.9,
    "target_response_time_s": 70,
    "fleet": {
        "profile": {
            "name": "tiny",
            "rx_w": 1.0,
            "tx_w": 2.0,
            "sensing_w": 3.0,
            "idle_w": 0.2,
            "motion_w_at_mps": [[1.0, 4.0]],
            "battery_j": 455.0,
            "max_speed_mps": 2.0,
        },
        "available": 3,
    },
    "connectivity": 8,
    "solver": {"time_limit_s": 600},
    "base_station": {"x_m": 40, "y_m": 30, "reference_distance_m": 20},
}


@pytest.mark.parametrize(
    ("data", "free", "most"),
    [(FUZZ473, 9, 8), (FUZZ350, 12, 10)],
    ids=["fuzz473", "fuzz350"],
)
def test_infeasible_with_exact_best_effort(data: dict[str, Any], free: int, most: int) -> None:
    oracle = solve_exhaustively(data)
    assert (oracle.fleet_size, oracle.free_cells, oracle.max_explored_cells_with_all) == (None, free, most)
    plan = plan_mission(parse_scenario(proving(data)))
    assert plan.status == "infeasible"
    assert plan.trials[-1].outcome == "infeasible"
    assert plan.explored_cells == most
    assert plan.max_explorable_fraction == pytest.approx(most / free, abs=1e-6)
    assert plan.max_explorable_fraction_upper_bound == pytest.approx(most / free, abs=1e-6)
    check_plan(plan, data)
    check_trials_monotone(plan)
