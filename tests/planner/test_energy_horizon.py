"""The energy horizon (``energy_horizon``): known answers worked by hand, and what a plan shows.

The corridor below has 5 cells of 10 m in a row, the start in the first, ERR 1.0 (K = 5), TRT
100 s of 10 s epochs (N = 10 instants, 9 transitions). The profile ``tiny`` draws per epoch:
fixed (P_RX + P_idle) 2 W x 10 s = 20 J, motion 2 W x 10 s = 20 J, sensing and transmission
(3 + 1) W x 10 s = 40 J. One robot explores the corridor in 4 moves of 20 + 20 + 40 = 80 J,
320 J, completing at instant 4 (4 epochs); under "trt" it then pays 5 more fixed draws, 100 J.

- battery 420 J: one robot, 4 epochs, under every horizon.
- battery 320 J: "trt" has no plan with any number of robots (every robot pays at least
  9 x 20 = 180 J of fixed draw, and whoever enters the fourth new cell at instant 4 has paid
  4 x 80; any split of the cells between robots makes the second robot cross explored cells
  at 40 J a move and arrive later); "completion" and "last_move": one robot, 4 epochs.
- battery 319 J: one robot cannot pay 320 J. Two robots: the first explores cells 1-3 (240 J),
  the second waits one epoch (20 J), follows over explored cells 1-3 (3 x 40 J) and explores
  cell 4 at instant 5 (80 J), 220 J: completion 5 epochs, and the first pays 240 + 2 x 20 =
  280 J to instant 5 under "completion". Completion 4 would need the second robot at cell 3 at
  instant 3, entering cells 1-3 with the first (80 J each, 240 J) and then cell 4 (80 J): 320 J.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import pytest

from app.planner import ReplanRequest, parse_scenario, plan_mission, replan_mission
from app.planner.compile.horizon import charged_transitions, completion_instant, end_at_completion
from tests.planner.budgets import proving
from tests.planner.conftest import load_example
from tests.planner.invariants import check_plan
from tests.planner.test_oracle_selfcheck import tiny

MODES = ("trt", "completion", "last_move")


def corridor(
    battery_j: float, horizon: str, formulation: str = "default", available: int = 2
) -> dict[str, Any]:
    return proving(
        {
            "name": "corridor",
            "area": {"width_m": 50, "height_m": 10},
            "cell_size_m": 10,
            "speed_mps": 1.0,
            "start": {"x_m": 5, "y_m": 5},
            "exploration_rate": 1.0,
            "target_response_time_s": 100,
            "fleet": {"profile": tiny(battery_j), "available": available},
            "energy_horizon": horizon,
            "solver": {"formulation": formulation},
        }
    )


@pytest.mark.parametrize("formulation", ["default", "paper"])
@pytest.mark.parametrize(
    ("battery_j", "horizon", "expected"),
    [
        (420.0, "trt", (1, 4)),
        (420.0, "completion", (1, 4)),
        (420.0, "last_move", (1, 4)),
        (320.0, "trt", (None, None)),
        (320.0, "completion", (1, 4)),
        (320.0, "last_move", (1, 4)),
        (319.0, "trt", (None, None)),
        (319.0, "completion", (2, 5)),
        (319.0, "last_move", (2, 5)),
    ],
)
def test_corridor_known_answers(
    battery_j: float, horizon: str, expected: tuple[int | None, int | None], formulation: str
) -> None:
    plan = plan_mission(parse_scenario(corridor(battery_j, horizon, formulation)))
    assert (plan.fleet_size, plan.completion_epochs) == expected
    assert plan.energy_horizon == horizon
    if expected[0] is not None:
        assert plan.optimal and plan.fleet_size_proven_minimal
    else:
        assert plan.status == "infeasible"


@pytest.mark.parametrize("horizon", ["completion", "last_move"])
def test_the_plan_ends_at_completion(horizon: str) -> None:
    """With the mission ending at completion, every robot stays and its battery holds after tau;
    under "completion" every robot has paid the fixed draw up to tau, under "last_move" only up
    to its own last move."""
    plan = plan_mission(parse_scenario(corridor(319.0, horizon)))
    tau = plan.completion_epochs
    assert tau == 5
    fixed_j = 20.0
    for robot in plan.robots:
        cells = [(p.col, p.row) for p in robot.path]
        assert len(set(cells[tau:])) == 1
        assert len(set(robot.battery_j[tau:])) == 1
        moves = [t for t in range(len(cells) - 1) if cells[t + 1] != cells[t]]
        spent = robot.battery_j[0] - robot.battery_j[-1]
        if horizon == "completion":
            assert spent >= fixed_j * tau - 1e-6
        else:
            # Its last move is at transition moves[-1]; nothing is drawn after it.
            assert robot.battery_j[moves[-1] + 1] == robot.battery_j[-1]
        assert min(robot.battery_j) >= -1e-6


def test_a_long_trt_is_feasible_once_robots_are_not_left_running() -> None:
    """100 x 100 m of quadrupeds, TRT 3600 s (360 instants of 10 s): the fixed draw to t_N,
    96.1 W x 10 s x 359 = 345 kJ of 350 kJ, leaves too little for 70 cells under "trt". One robot
    explores the 69 cells it needs in 69 epochs when it is recalled at completion, at most
    69 x (961 + 1,088.6 x sqrt(2) + 928.1) J = 237 kJ (fixed, diagonal motion at 1 m/s, sensing
    and transmission)."""
    example = load_example("quadrupeds-recalled-at-completion")  # also the OpenAPI example
    assert example["energy_horizon"] == "completion"
    scenario = {**example, "energy_horizon": "trt", "fleet": {"profile": "quadruped", "available": 3}}
    paper = plan_mission(parse_scenario(scenario))
    assert paper.status == "infeasible"
    assert paper.infeasibility is not None and paper.infeasibility.binding_resource == "energy"
    for horizon in ("completion", "last_move"):
        plan = plan_mission(parse_scenario({**example, "energy_horizon": horizon}))
        assert (plan.fleet_size, plan.completion_epochs, plan.optimal) == (1, 69, True)
        # 69 exploring moves in 69 epochs, each paying the fixed draw, its motion (times sqrt(2)
        # when diagonal) and the cell's sensing and transmission; nothing after instant 69.
        robot = plan.robots[0]
        cells = [(p.col, p.row) for p in robot.path]
        diagonal = sum(1 for a, b in itertools.pairwise(cells[:70]) if a[0] != b[0] and a[1] != b[1])
        expected = 69 * (961.0 + 928.1) + (69 - diagonal) * 1088.6 + diagonal * 1088.6 * math.sqrt(2)
        assert robot.battery_j[0] - robot.battery_j[-1] == pytest.approx(expected, rel=1e-9)
        assert robot.battery_j[69:] == [robot.battery_j[-1]] * (len(cells) - 69)


def test_charged_transitions_follow_the_definitions() -> None:
    # Robot 0 moves at transitions 0 and 3 (waits at 1 and 2); robot 1 never moves.
    paths = [[0, 1, 1, 1, 2, 2, 2], [0, 0, 0, 0, 0, 0, 0]]
    assert charged_transitions("trt", paths, 5) == [6, 6]
    assert charged_transitions("completion", paths, 5) == [5, 5]
    assert charged_transitions("last_move", paths, 5) == [4, 0]
    # A move after tau does not count: the plan is cut there first.
    late = [[0, 0, 0, 1, 2, 2, 2]]
    assert charged_transitions("last_move", end_at_completion(late, 3), 3) == [3]
    assert end_at_completion(late, 3) == [[0, 0, 0, 1, 1, 1, 1]]
    assert completion_instant([1, 2, 4, 5, 5], 4) == 2
    assert completion_instant([1, 2, 3], 4) == 2  # never: the last instant


def test_the_horizon_is_validated_by_name() -> None:
    with pytest.raises(Exception, match="energy_horizon"):
        parse_scenario(corridor(320.0, "forever"))


@pytest.mark.parametrize("horizon", MODES)
def test_a_replan_keeps_a_low_robot_only_when_it_can_power_down(horizon: str) -> None:
    """The corridor with a 420 J battery: one robot. At 10 s it reports 100 J at cell 1. The
    replan has 9 instants left; the fixed draw to their end is 8 x 20 = 160 J, more than it has,
    so under "trt" and "completion" it is in no plan (cannot_last) and a reinforcement does the
    rest. Under "last_move" it is kept: it can still afford one exploring move (80 J) and power
    down after it."""
    scenario = parse_scenario(corridor(420.0, horizon))
    parent = plan_mission(scenario)
    robot = parent.robots[0]
    at = robot.path[1]
    request = ReplanRequest.model_validate(
        {
            "elapsed_s": 10,
            "robots": [{"robot_id": 1, "status": "active", "x_m": at.x_m, "y_m": at.y_m, "battery_j": 100.0}],
            "reinforcements": True,
        }
    )
    plan = replan_mission(scenario, parent, request)
    assert plan.replan is not None and plan.feasible
    assert plan.energy_horizon == horizon
    if horizon == "last_move":
        assert plan.replan.cannot_last == [] and 1 in plan.replan.continuing
    else:
        assert plan.replan.cannot_last == [1] and 1 not in plan.replan.continuing
    for r in plan.robots:
        assert min(r.battery_j) >= -1e-6


@pytest.mark.parametrize("objective", ["robots", "cost"])
@pytest.mark.parametrize("horizon", MODES)
def test_a_mix_whose_cheap_robots_suffice_once_recalled(objective: str, horizon: str) -> None:
    """tests/planner/test_oracle_fleet.py's corridor of 5 cells from the middle, N = 4, K = 5,
    with a mix of wheeled robots (72 kJ, cost 0.5) and "weak" ones (170 J, cost 0.2). A weak
    robot doing one side alone moves 2 -> 3 -> 4 (80 + 80 J) and completes at instant 2; under
    "trt" it then pays one more fixed draw (20 J): 180 J > 170 J, so a weak side needs a relay of
    two (120 J and 140 J) and completes at 3. Under "completion" and "last_move" the mission ends
    at 2 and the walk costs 160 J: two weak robots (cost 0.4) do both sides.

    - "robots": two robots either way; "trt": only (2, 0) (cost 1.0), completion 2; the others:
      (0, 2), the cheapest pair, completion 2.
    - "cost": "trt": (1, 2) at 0.9 (a wheeled side and a relay), completion 3; the others:
      (0, 2) at 0.4, completion 2."""
    data = proving(
        {
            "name": "mix",
            "area": {"width_m": 50, "height_m": 10},
            "cell_size_m": 10,
            "speed_mps": 1.0,
            "epoch_s": 10,
            "start": {"x_m": 25, "y_m": 5},
            "exploration_rate": 1.0,
            "target_response_time_s": 40,
            "fleet": {
                "mix": [
                    {"profile": "wheeled", "available": 2, "cost": 0.5},
                    {"profile": tiny(170.0) | {"name": "weak"}, "available": 3, "cost": 0.2},
                ],
                "objective": objective,
            },
            "energy_horizon": horizon,
        }
    )
    plan = plan_mission(parse_scenario(data))
    check_plan(plan, data)
    assert plan.composition is not None
    counts = tuple(entry.count for entry in plan.composition)
    expected = {
        ("robots", "trt"): ((2, 0), 2),
        ("cost", "trt"): ((1, 2), 3),
    }.get((objective, horizon), ((0, 2), 2))
    assert (counts, plan.completion_epochs) == expected
    assert plan.optimal


@pytest.mark.parametrize("horizon", MODES)
def test_the_shortest_trt_of_the_corridor(horizon: str) -> None:
    """The corridor at 320 J with TRT 30 s (3 instants): the 4 exploring moves need 5 instants,
    so the shortest TRT is 50 s under every horizon (under "trt" exactly: the 320 J pay the 4
    moves and no more fixed draw; a longer TRT fails there, and the search over horizons decides
    each. Under "completion" and "last_move" every longer TRT works too, and it bisects)."""
    data = {**corridor(320.0, horizon), "target_response_time_s": 30}
    plan = plan_mission(parse_scenario(data))
    assert plan.status == "infeasible" and plan.infeasibility is not None
    why = plan.infeasibility
    assert (why.shortest_trt_s, why.shortest_trt_proven, why.shortest_trt_completion_s) == (50.0, True, 40.0)
