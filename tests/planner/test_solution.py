"""The replay of joint paths (eq. 8) against EnergyModel.transition_j, the one place the sum is
defined: the replay inlines it for speed, and must give the same floats, bit for bit."""

from __future__ import annotations

import random

import pytest

from app.planner import parse_scenario
from app.planner.compile.horizon import charged_transitions, completion_instant, end_at_completion
from app.planner.compile.instance import build_instance
from app.planner.compile.solution import Solution, explored_sets, replay


def _walks(
    neighbours: list[list[int]], start: int, robots: int, instants: int, rng: random.Random
) -> list[list[int]]:
    paths = []
    for _ in range(robots):
        path = [start]
        for _ in range(instants - 1):
            options = [path[-1], *neighbours[path[-1]]]
            path.append(rng.choice(options))
        paths.append(path)
    return paths


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("horizon", ["trt", "completion", "last_move"])
def test_replay_is_transition_j_summed(seed: int, horizon: str) -> None:
    rng = random.Random(seed)
    scenario = parse_scenario(
        {
            "name": "replay",
            "area": {"width_m": 70, "height_m": 50},
            "cell_size_m": 10,
            "speed_mps": 1.0,
            "start": {"x_m": 5, "y_m": 5},
            "blocked_cells": [[3, 1], [3, 2], [4, 2]],
            "base_station": {"x_m": 60.0, "y_m": 40.0, "path_loss_exponent": 3.0},
            "exploration_rate": rng.choice([0.3, 0.6, 0.9]),
            "target_response_time_s": 200,
            "fleet": {"profile": rng.choice(["wheeled", "quadruped"]), "available": 4},
            "energy_horizon": horizon,
        }
    )
    instance = build_instance(scenario)
    grid, energy = instance.grid, instance.energy
    paths = _walks(grid.neighbours, instance.start, rng.randint(1, 4), instance.instants, rng)
    solution = Solution.replayed(instance, paths)
    # The same, from the definitions: cut at completion, charged transitions, transition_j.
    counts = [len(s) for s in explored_sets(paths)]
    tau = completion_instant(counts, instance.required_cells)
    cut = paths if horizon == "trt" else end_at_completion(paths, tau)
    charged = charged_transitions(horizon, cut, tau)
    sets = explored_sets(cut)
    for r, path in enumerate(cut):
        battery = [energy.battery_j]
        for t in range(len(path) - 1):
            explores = path[t + 1] not in sets[t]
            battery.append(
                battery[-1] - energy.transition_j(grid, path[t], path[t + 1], explores, t < charged[r])
            )
        assert solution.replay.battery_j[r] == battery
    assert solution.paths == cut
    assert solution.replay.explored_by_instant == [len(s) for s in sets]
    assert replay(grid, [energy], cut).explored_by_instant == [len(s) for s in sets]
