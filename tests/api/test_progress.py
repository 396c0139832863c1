"""Anytime progress (issue 9): while a mission's search runs, its status shows the best plan
found so far: fleet size, the smallest size not yet ruled out, completion and its bound."""

from __future__ import annotations

import random
from typing import Any

from fastapi.testclient import TestClient

from tests.conftest import FINISHED, wait_for_status


def quadruped_block() -> dict[str, Any]:
    """500 x 500 m at 10 m cells, 10% obstacles, quadrupeds at 1 m/s: the transit bound leaves
    19 robots open, a first greedy plan needs more, and the search then takes seconds per size."""
    rng = random.Random(0)
    blocked = [[c, r] for r in range(50) for c in range(50) if (c, r) != (0, 0) and rng.random() < 0.1]
    return {
        "name": "quadruped-500m",
        "area": {"width_m": 500, "height_m": 500},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "start": {"x_m": 5, "y_m": 5},
        "blocked_cells": blocked,
        "exploration_rate": 0.7,
        "target_response_time_s": 1800,
        "fleet": {"profile": "quadruped", "available": 40},
    }


def test_running_mission_shows_its_best_plan_so_far(broker_client: TestClient) -> None:
    created = broker_client.post("/missions", json=quadruped_block())
    assert created.status_code == 202, created.text
    mission_id = created.json()["id"]
    assert created.json()["progress"]["best"] is None
    running = wait_for_status(
        broker_client, mission_id, {"running"}, until=lambda body: body["progress"]["best"] is not None
    )
    best = running["progress"]["best"]
    assert best["fleet_size_lower_bound"] == 19
    assert best["fleet_size"] >= 19
    assert best["completion_lower_bound_epochs"] <= best["completion_epochs"] <= 179
    assert best["completion_s"] == best["completion_epochs"] * 10.0
    done = wait_for_status(broker_client, mission_id, FINISHED, timeout_s=300)
    assert done["status"] == "succeeded", done
    # The answer is at least as good as any plan shown on the way, and it is no longer shown.
    assert done["result"]["fleet_size"] <= best["fleet_size"]
    assert done["progress"]["best"] is None
