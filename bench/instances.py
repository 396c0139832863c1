"""The fixed benchmark suite: scenario documents generated from fixed seeds."""

from __future__ import annotations

import random
from typing import Any

SMALL_BATTERY = {
    "name": "small-battery",
    "description": "A wheeled robot with a 6 kJ battery: energy binds on every instance.",
    "rx_w": 4.0,
    "tx_w": 4.95,
    "sensing_w": 12.0,
    "idle_w": 0.29,
    "motion_w_at_mps": [[1.0, 7.4]],
    "battery_j": 6000.0,
    "max_speed_mps": 2.0,
}


def grid_scenario(
    name: str,
    cols: int,
    rows: int,
    instants: int,
    *,
    profile: str | dict[str, Any] = "wheeled",
    obstacle_fraction: float = 0.0,
    seed: int = 0,
    exploration_rate: float = 0.7,
    available: int = 10,
    time_limit_s: float = 60.0,
    formulation: str = "default",
) -> dict[str, Any]:
    """An open or randomly obstructed grid of 10 m cells, start in the south-west corner."""
    rng = random.Random(seed)
    blocked = [
        [c, r]
        for r in range(rows)
        for c in range(cols)
        if (c, r) != (0, 0) and rng.random() < obstacle_fraction
    ]
    return {
        "name": name,
        "area": {"width_m": 10 * cols, "height_m": 10 * rows},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "blocked_cells": blocked,
        "exploration_rate": exploration_rate,
        "target_response_time_s": 10 * instants,
        "fleet": {"profile": profile, "available": available},
        "solver": {"time_limit_s": time_limit_s, "formulation": formulation},
    }
