"""Exactness on tiny grids: the planner's answer equals an exhaustive search over all joint paths.

For each scenario the oracle (:mod:`tests.planner.oracle`, written from the specification alone)
gives the minimal fleet size and, at that size, the minimal completion time, or, when no fleet of at
most TFS robots meets the target, the most cells TFS robots can explore by t_N. The planner must give
the same numbers with ``status == "optimal"`` (or a proven infeasibility), under both formulations,
and every plan must pass the invariant checks of :mod:`tests.planner.invariants`.

The expected numbers are pinned next to each scenario so that a change in the oracle shows too; they
are the oracle's, several of them derived by hand below (and in ``test_oracle_selfcheck.py``).

Energy of the inline profile ``tiny`` (rx 1, tx 1, sensing 3, idle 1 W; motion 2 W at 1 m/s) with
10 s epochs: fixed 20 J per transition, straight move 20 J, diagonal move 28.28 J, entering an
unexplored cell 40 J (without a base station). A straight exploring move costs 80 J in all.
"""

from __future__ import annotations

import copy
from typing import Any

import pytest

from app.planner import plan_mission
from app.planner.types.plan import Plan
from app.planner.types.scenario import parse_scenario
from tests.planner.budgets import proving
from tests.planner.invariants import check_plan, check_trials_monotone
from tests.planner.oracle import OracleAnswer, solve_exhaustively

# The centre of a 3 x 3 grid, or cell (1, 1) of a 4 x 3 grid.
CENTRE_OBSTACLE = [{"x_m": 10, "y_m": 10, "width_m": 10, "height_m": 10}]


def tiny(battery_j: float, **powers: Any) -> dict[str, Any]:
    profile: dict[str, Any] = {
        "name": "tiny",
        "rx_w": 1.0,
        "tx_w": 1.0,
        "sensing_w": 3.0,
        "idle_w": 1.0,
        "motion_w_at_mps": [[1.0, 2.0]],
        "battery_j": battery_j,
        "max_speed_mps": 2.0,
    }
    profile.update(powers)
    return profile


def sc(
    name: str,
    width: float,
    height: float,
    trt: float,
    err: float,
    tfs: int,
    profile: str | dict[str, Any] = "wheeled",
    **extra: Any,
) -> dict[str, Any]:
    """A scenario with 10 m cells, 1 m/s, 10 s epochs, start in cell (0, 0) and the centre obstacle
    unless ``extra`` says otherwise (``None`` removes a field)."""
    data: dict[str, Any] = {
        "name": name,
        "area": {"width_m": width, "height_m": height},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "obstacles": CENTRE_OBSTACLE,
        "exploration_rate": err,
        "target_response_time_s": trt,
        "fleet": {"profile": profile, "available": tfs},
        "connectivity": 8,
        # Generous: every case ends with a proof well before it, so the clock never decides.
        "solver": {"time_limit_s": 600},
    }
    data.update(extra)
    return {k: v for k, v in data.items() if v is not None}


# (scenario, (fleet size, completion epochs, max cells with all TFS robots when infeasible))
CASES: list[tuple[dict[str, Any], tuple[int | None, int | None, int | None]]] = [
    # 3 x 3 ring of 8 cells from the corner, wheeled (energy never binds here), N = 5.
    # K = 6: one robot explores at most 5; two walking opposite ways have 7 at t_4 and 5 at t_3.
    (sc("w33-ring-e07", 30, 30, 50, 0.7, 3), (2, 3, None)),
    # K = 8: two robots have 9 >= 8 at t_5, 7 at t_4.
    (sc("w33-ring-full", 30, 30, 50, 1.0, 3), (2, 4, None)),
    # N = 3, K = 8: the corner has two free neighbours: at most 1 + 2 + 3 = 6 cells. Infeasible.
    (sc("w33-ring-short-infeasible", 30, 30, 30, 1.0, 3), (None, None, 6)),
    # Quadruped, K = 4 of 8, N = 4: one robot walks 3 new cells (1 + 3 = 4 at t_4).
    (sc("q33-one-robot", 30, 30, 40, 0.5, 2, "quadruped"), (1, 3, None)),
    # 4 x 3 with (1, 1) blocked: 11 free, K = ceil(6.6) = 7, N = 5.
    (sc("w43-e06", 40, 30, 50, 0.6, 3), (2, 3, None)),
    (sc("w43-conn4", 40, 30, 60, 1.0, 3, connectivity=4), (2, 5, None)),
    # tiny on the ring, N = 7, K = 8. The fixed draw is 6 x 20 = 120 J. At 305 J each robot affords
    # 3 straight exploring moves (120 + 3 x 60 = 300), so two robots reach only 1 + 6 = 7 cells and
    # three are needed; the energy also delays completion (4 here against 3 at 310 J).
    (sc("t33-b305-energy-delays", 30, 30, 70, 1.0, 3, tiny(305)), (3, 4, None)),
    (sc("t33-b310", 30, 30, 70, 1.0, 3, tiny(310)), (3, 3, None)),
    # At 400 J two robots suffice (4 exploring moves each), as without any energy limit.
    (sc("t33-b400", 30, 30, 70, 1.0, 3, tiny(400)), (2, 4, None)),
    # N = 5, 250 J: fixed 80 J, then 2 exploring moves each (80 + 120 = 200; a third costs 60
    # more): 3 robots explore at most 1 + 6 = 7 < 8. Infeasible by energy (time alone allows it).
    (sc("t33-b250-infeasible", 30, 30, 50, 1.0, 3, tiny(250)), (None, None, 7)),
    (sc("t43-b285", 40, 30, 60, 0.8, 3, tiny(285)), (3, 4, None)),
    # Base station at the far corner (40, 30), d0 = 10 m: sensing + tx of a cell is
    # (3 + max(d, 10)^2 / 100) x 10 J, from 155 J at (1, 0) and 175 J at (0, 1) down to 40 J at
    # (3, 2). Three robots, completion 5; without the base station two robots, completion 4.
    (
        sc(
            "t43-bs-far",
            40,
            30,
            60,
            0.8,
            3,
            tiny(425),
            base_station={"x_m": 40, "y_m": 30, "reference_distance_m": 10},
        ),
        (3, 5, None),
    ),
    # Base station at the start, d0 = 10 m: sensing + tx from 40 J near the start to 160 J at
    # (3, 2); with 300 J batteries no fleet works. Without it: three robots, completion 3.
    (
        sc(
            "t43-bs-infeasible",
            40,
            30,
            50,
            0.7,
            3,
            tiny(300),
            base_station={"x_m": 5, "y_m": 5, "reference_distance_m": 10},
        ),
        (None, None, 7),
    ),
    # Built-in profiles with long epochs, where energy binds (values from the paper's tables).
    # Quadruped, 300 s epochs: fixed 28830 J, move 32658 J, sensing 27843 J per epoch; N = 5: after
    # 4 x 28830 J each robot affords 3 exploring moves (3 x 60501 <= 234680 < 4 x 60501), so the 7
    # new cells of K = 8 need 3 robots (time alone: 2).
    (sc("q43-epoch300", 40, 30, 1500, 0.7, 3, "quadruped", epoch_s=300), (3, 3, None)),
    # Wheeled, 1000 s epochs: fixed 4290 J, move 7400 J, sensing 16950 J; N = 4: 2 exploring moves
    # each (12870 + 2 x 24350 <= 72000 < 12870 + 3 x 24350), so K = 6 needs 3 robots.
    (sc("w33-epoch1000", 30, 30, 4000, 0.7, 3, "wheeled", epoch_s=1000), (3, 2, None)),
    # No start given: (0, 0) and (1, 1) blocked, the default start is (1, 0). 7 free, K = 6.
    (
        sc(
            "w33-default-start",
            30,
            30,
            50,
            0.8,
            3,
            obstacles=None,
            blocked_cells=[[0, 0], [1, 1]],
            start=None,
        ),
        (2, 3, None),
    ),
    # Quadruped at 2 m/s with the default epoch 10 / 2 = 5 s; N = floor(25 / 5) = 5, K = 5.
    (sc("q33-speed2", 30, 30, 25, 0.6, 3, "quadruped", speed_mps=2.0, epoch_s=None), (1, 4, None)),
    # Quadruped at 1.5 m/s: motion power interpolated, (108.86 + 211.22) / 2 = 160.04 W.
    (
        sc("q43-speed15", 40, 30, 1250, 0.7, 3, "quadruped", speed_mps=1.5, epoch_s=250),
        (2, 4, None),
    ),
    # K = ceil(0.05 x 11) = 1: the start cell, explored at t_1: completion 0.
    (sc("w43-k1", 40, 30, 30, 0.05, 2), (1, 0, None)),
    # 4-connectivity, N = 4, all 11 cells: time-infeasible whatever the battery.
    (
        sc("t43-conn4-infeasible", 40, 30, 40, 1.0, 3, tiny(1000), connectivity=4),
        (None, None, 8),
    ),
    (sc("t43-conn4-b330", 40, 30, 70, 0.9, 3, tiny(330), connectivity=4), (3, 6, None)),
    # 35 x 25 m: 4 x 3 cells, the last column and row have their centres on the area's edge (free).
    # The obstacle [20, 30] x [0, 10] blocks (2, 0). 11 free, K = ceil(8.25) = 9.
    (
        sc(
            "w43-ragged",
            35,
            25,
            50,
            0.75,
            3,
            obstacles=[{"x_m": 20, "y_m": 0, "width_m": 10, "height_m": 10}],
        ),
        (2, 4, None),
    ),
    # N = 5, 240 J: fixed 80 J, 2 straight exploring moves (80 + 2 x 60 = 200, a third would need
    # 260); K = 6 of 8 needs 5 new cells: 3 robots.
    (sc("t33-b240", 30, 30, 50, 0.75, 3, tiny(240)), (3, 2, None)),
    # N = 7, 300 J: 120 J fixed + 3 straight exploring moves x 60 J = 300 J exactly, so a robot that
    # explores three cells ends at exactly 0 J, which is allowed (battery >= 0).
    (sc("t33-exact-battery", 30, 30, 70, 1.0, 3, tiny(300)), (3, 4, None)),
    # 10 free cells ((1, 1) and (3, 2) removed); K = 7, not ceil(7.000000000000001) = 8.
    (sc("w43-err-rounding", 40, 30, 50, 0.7, 3, blocked_cells=[[3, 2]]), (2, 3, None)),
    # Open 3 x 3, N = 3, K = 7: 1 + 3 + 3 needs three robots, all exploring every transition.
    (sc("t33-three-needed", 30, 30, 30, 0.75, 3, tiny(200), obstacles=None), (3, 2, None)),
    # 4 x 4 with the (1, 1) obstacle: 15 free, K = 12, N = 7.
    (sc("t44-b365", 40, 40, 70, 0.8, 3, tiny(365)), (3, 5, None)),
    # Cases where the counting bounds do not decide R - 1: the proof must come from the model.
    (
        sc(
            "t33-bs-r2-infeasible",
            30,
            30,
            50,
            0.8,
            3,
            tiny(520, rx_w=0.5, tx_w=2.0, idle_w=0.2, motion_w_at_mps=[[1.0, 1.0]]),
            obstacles=None,
            start={"x_m": 5, "y_m": 15},
            blocked_cells=[[0, 2]],
            base_station={"x_m": 40, "y_m": 30, "reference_distance_m": 10},
        ),
        (3, 2, None),
    ),
    (
        sc(
            "q34-conn4-infeasible",
            30,
            40,
            40,
            0.9,
            3,
            "quadruped",
            obstacles=None,
            start={"x_m": 25, "y_m": 15},
            blocked_cells=[[1, 3]],
            connectivity=4,
        ),
        (None, None, 9),
    ),
    (
        sc(
            "t34-conn4-energy-infeasible",
            30,
            40,
            40,
            0.6,
            3,
            tiny(190, rx_w=0.5, tx_w=2.0, idle_w=0.2, motion_w_at_mps=[[1.0, 1.0]]),
            obstacles=None,
            blocked_cells=[[2, 1], [0, 2]],
            connectivity=4,
        ),
        (None, None, 5),
    ),
]

FORMULATIONS = ("default", "paper")
SLOW = {"t44-b365"}  # 15-60 s with the paper formulation; deselect with -m "not slow"
PARAMS = [
    pytest.param(data, expected, id=data["name"], marks=[pytest.mark.slow] if data["name"] in SLOW else [])
    for data, expected in CASES
]


def _with_formulation(data: dict[str, Any], formulation: str) -> dict[str, Any]:
    out = copy.deepcopy(data)
    out["solver"]["formulation"] = formulation
    return out


@pytest.mark.parametrize(("data", "expected"), PARAMS)
def test_oracle_answers_are_pinned(
    data: dict[str, Any], expected: tuple[int | None, int | None, int | None]
) -> None:
    got = solve_exhaustively(data)
    assert (got.fleet_size, got.completion_epochs, got.max_explored_cells_with_all) == expected


def _assert_matches(plan: Plan, oracle: OracleAnswer) -> None:
    got = (plan.grid.free_cells, plan.grid.required_cells, plan.grid.instants)
    assert got == (oracle.free_cells, oracle.required_cells, oracle.instants)
    assert plan.fleet_size == oracle.fleet_size, plan.message
    assert plan.completion_epochs == oracle.completion_epochs, plan.message
    if oracle.fleet_size is not None:
        assert plan.feasible is True
        assert plan.status == "optimal", plan.message
        assert plan.optimal is True
        assert plan.fleet_size_proven_minimal is True
    else:
        assert plan.feasible is False
        assert plan.status == "infeasible", plan.message
        assert plan.max_explorable_fraction is not None
        explorable = round(plan.max_explorable_fraction * oracle.free_cells)
        assert explorable == oracle.max_explored_cells_with_all


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize(("data", "expected"), PARAMS)
def test_planner_matches_exhaustive_search(
    data: dict[str, Any],
    expected: tuple[int | None, int | None, int | None],
    formulation: str,
) -> None:
    scenario_data = _with_formulation(data, formulation)
    oracle = solve_exhaustively(scenario_data)
    plan = plan_mission(parse_scenario(proving(scenario_data)))
    check_plan(plan, scenario_data)
    check_trials_monotone(plan)
    _assert_matches(plan, oracle)


def _corrupt_robot(plan: Plan, **update: Any) -> Plan:
    robots = [plan.robots[0].model_copy(update=update), *plan.robots[1:]]
    return plan.model_copy(update={"robots": robots})


def test_invariant_checks_catch_broken_plans() -> None:
    """The checker is only worth running if it fails on wrong plans: corrupt a correct one."""
    data, _ = CASES[0]  # w33-ring-e07: two robots, completion 3
    plan = plan_mission(parse_scenario(data))
    check_plan(plan, data)
    robot = plan.robots[0]

    battery = [*robot.battery_j[:-1], robot.battery_j[-1] + 1.0]
    with pytest.raises(AssertionError, match="energy model gives"):
        check_plan(_corrupt_robot(plan, battery_j=battery), data)

    far = robot.path[1].model_copy(update={"col": 2, "row": 2, "x_m": 25.0, "y_m": 25.0})
    with pytest.raises(AssertionError, match="is not a stay or a 8-connected neighbour"):
        check_plan(_corrupt_robot(plan, path=[robot.path[0], far, *robot.path[2:]]), data)

    blocked = robot.path[1].model_copy(update={"col": 1, "row": 1, "x_m": 15.0, "y_m": 15.0})
    with pytest.raises(AssertionError, match="is blocked or outside the area"):
        check_plan(_corrupt_robot(plan, path=[robot.path[0], blocked, *robot.path[2:]]), data)

    with pytest.raises(AssertionError, match="paid sensing"):
        check_plan(_corrupt_robot(plan, cells_explored=robot.cells_explored + 1), data)

    timeline = list(plan.timeline)
    timeline[2] = timeline[2].model_copy(update={"explored_cells": timeline[2].explored_cells + 1})
    with pytest.raises(AssertionError, match="union of the paths gives"):
        check_plan(plan.model_copy(update={"timeline": timeline}), data)

    late = plan.model_copy(update={"completion_epochs": 4, "completion_s": 40.0})
    with pytest.raises(AssertionError, match="timeline gives 3"):
        check_plan(late, data)

    trials = list(plan.trials)
    with pytest.raises(AssertionError, match="first feasible trial"):
        check_trials_monotone(plan.model_copy(update={"trials": trials[1:], "fleet_size": 1}))
