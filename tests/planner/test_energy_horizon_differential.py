"""The planner against the exhaustive oracle under the energy horizons "completion" and "last_move".

Scenarios: :func:`tests.planner.test_differential.random_scenario` with ``energy_horizon`` set,
as drawn and with the TRT 1-3 epochs longer. The generator sizes the horizon to about what the
fleet needs and the battery to the fixed draw of the whole horizon plus a number of exploring
moves, so as drawn the horizons seldom change the answer; with a longer TRT the mission can end
well before t_N, which is what the horizons are about (``trt`` then pays the extra fixed draw,
``completion`` and ``last_move`` do not). Also the hand-worked scenarios of
:mod:`tests.planner.test_energy_horizon_oracle`.

For each, the planner's answer must be the oracle's (the fleet size proven minimal and the minimal
completion proven optimal, or the proven infeasibility with the most explorable cells), and every
plan must pass :func:`tests.planner.invariants.check_plan`, which recomputes the batteries under the
scenario's horizon. The oracle alone checks that the modes are nested (trt plans are completion
plans, completion plans are last_move plans).
"""

from __future__ import annotations

import json
import math
import os
import random
from functools import cache
from typing import Any

import pytest

from app.planner import Plan, parse_scenario, plan_mission
from tests.planner.budgets import proving
from tests.planner.invariants import check_plan, check_trials_monotone, completion_index
from tests.planner.oracle import ENERGY_HORIZONS, EnergyHorizon, OracleAnswer, build_spec, solve_exhaustively
from tests.planner.test_differential import FORMULATIONS, _assert_same_answer, dec, random_scenario
from tests.planner.test_energy_horizon_oracle import corridor_from_west, x_corridor

# 30 seeds by default; for a wider sweep set SARPLAN_HORIZON_SEEDS (e.g. 500).
SEEDS = range(int(os.environ.get("SARPLAN_HORIZON_SEEDS", "30")))
NEW_HORIZONS: tuple[EnergyHorizon, ...] = ("completion", "last_move")
STRETCHES = ("as-drawn", "longer-trt")


def horizon_scenario(seed: int, stretch: str, horizon: EnergyHorizon) -> tuple[dict[str, Any], str]:
    """``random_scenario(seed)`` under ``horizon``, its TRT 1-3 epochs longer with "longer-trt"
    (the float nearest: N grows by that many epochs, or one fewer when the float is just below),
    and how it was drawn."""
    data, built = random_scenario(seed)
    how = f"seed {seed} ({built['trt']}; battery {built['battery']})"
    if stretch == "longer-trt":
        extra = random.Random(f"longer-trt-{seed}").choice((1, 2, 3))
        data["target_response_time_s"] = float(dec(data["target_response_time_s"]) + extra * built["epoch"])
        how += f", TRT {extra} epochs longer"
    data["energy_horizon"] = horizon
    return data, how


@cache
def _oracle(seed: int, stretch: str, horizon: EnergyHorizon) -> OracleAnswer:
    return solve_exhaustively(horizon_scenario(seed, stretch, horizon)[0])


def _plan(data: dict[str, Any], formulation: str) -> Plan:
    doc = json.loads(json.dumps(data))
    doc.setdefault("solver", {})["formulation"] = formulation
    plan = plan_mission(parse_scenario(proving(doc)))
    check_plan(plan, doc)
    check_trials_monotone(plan)
    return plan


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("horizon", NEW_HORIZONS)
@pytest.mark.parametrize("stretch", STRETCHES)
@pytest.mark.parametrize("seed", SEEDS)
def test_planner_matches_oracle_under_energy_horizon(
    seed: int, stretch: str, horizon: EnergyHorizon, formulation: str
) -> None:
    data, how = horizon_scenario(seed, stretch, horizon)
    where = f"{how}, {horizon}, {formulation}; scenario:\n{json.dumps(data)}"
    _assert_same_answer(_plan(data, formulation), _oracle(seed, stretch, horizon), where)


def _fleet(a: OracleAnswer) -> float:
    return math.inf if a.fleet_size is None else a.fleet_size


@pytest.mark.parametrize("stretch", STRETCHES)
@pytest.mark.parametrize("seed", SEEDS)
def test_energy_horizons_are_nested(seed: int, stretch: str) -> None:
    """fleet(last_move) <= fleet(completion) <= fleet(trt), completions ordered alike at equal
    fleets; with no fleet size, completion's most cells are trt's (the mission runs to t_N) and
    last_move's at least as many."""
    trt, completion, last_move = (_oracle(seed, stretch, h) for h in ENERGY_HORIZONS)
    where = f"{horizon_scenario(seed, stretch, 'trt')[1]}: {trt}, {completion}, {last_move}"
    assert _fleet(last_move) <= _fleet(completion) <= _fleet(trt), where
    for fewer, more in ((completion, trt), (last_move, completion)):
        if fewer.fleet_size is not None and fewer.fleet_size == more.fleet_size:
            assert fewer.completion_epochs is not None and more.completion_epochs is not None, where
            assert fewer.completion_epochs <= more.completion_epochs, where
    if completion.fleet_size is None:
        assert completion.max_explored_cells_with_all == trt.max_explored_cells_with_all, where
    if last_move.fleet_size is None:
        assert completion.max_explored_cells_with_all is not None, where
        assert last_move.max_explored_cells_with_all is not None, where
        assert last_move.max_explored_cells_with_all >= completion.max_explored_cells_with_all, where


def test_the_seeds_tell_the_horizons_apart() -> None:
    """The seeds do reach cases where the horizon changes the oracle's answer (so that a change
    of the generator shows): 30 seeds give 8 for completion against trt, 5 for last_move against
    completion (all in the most cells: a robot that stops early explores more)."""
    pairs = [(s, st) for s in SEEDS for st in STRETCHES]
    changed = {
        "completion": sum(_oracle(s, st, "completion") != _oracle(s, st, "trt") for s, st in pairs),
        "last_move": sum(_oracle(s, st, "last_move") != _oracle(s, st, "completion") for s, st in pairs),
    }
    assert changed["completion"] >= 6 and changed["last_move"] >= 4, changed


HAND_WORKED = {
    "corridor-170j-n10": corridor_from_west(170, 100),
    "corridor-159j-n10": corridor_from_west(159, 100),
    "corridor-k1": corridor_from_west(170, 100, err=0.3),
    "waiting-159j": corridor_from_west(159, 50, available=2),
    "waiting-160j": corridor_from_west(160, 50, available=2),
    **{f"x-{b}j": x_corridor(b, 2) for b in (159, 160, 179, 180, 199, 200)},
    "x-170j-alone": x_corridor(170, 1),
}


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("horizon", ENERGY_HORIZONS)
@pytest.mark.parametrize("case", HAND_WORKED)
def test_planner_on_the_hand_worked_scenarios(case: str, horizon: EnergyHorizon, formulation: str) -> None:
    data = {**HAND_WORKED[case], "energy_horizon": horizon}
    where = f"{case}, {horizon}, {formulation}"
    _assert_same_answer(_plan(data, formulation), solve_exhaustively(data), where)


def _with_robot(plan: Plan, index: int, **update: Any) -> Plan:
    robots = list(plan.robots)
    robots[index] = robots[index].model_copy(update=update)
    return plan.model_copy(update={"robots": robots})


def test_invariant_checks_catch_plans_charged_past_their_end() -> None:
    """check_plan fails on a plan that moves after its completion, or whose batteries go on
    falling after it ("completion") or after the robot's last move ("last_move")."""
    # Corridor from the west at 170 J, N = 10: one robot, met at t_3 (position 2).
    data = {**corridor_from_west(170, 100), "energy_horizon": "completion"}
    plan = _plan(data, "default")
    robot = plan.robots[0]
    fixed = build_spec(data).energy.fixed_j
    cells = [[(p.col, p.row) for p in r.path] for r in plan.robots]
    c = completion_index(cells, 3)
    assert (c, cells[0][c:]) == (2, [(2, 0)] * 8)
    # Back to cell 1 at t_4 and on to cell 2 again at t_5: one-cell steps, the cells explored.
    back = robot.path[c + 1].model_copy(update={"col": 1, "x_m": 15.0})
    path = [*robot.path[: c + 1], back, *robot.path[c + 2 :]]
    with pytest.raises(AssertionError, match="moves after the completion instant 3"):
        check_plan(_with_robot(plan, 0, path=path), data)
    # The fixed draw charged to t_N, as under trt.
    battery = [b if i <= c else robot.battery_j[c] - (i - c) * fixed for i, b in enumerate(robot.battery_j)]
    with pytest.raises(AssertionError, match=r"instant 4: battery .* energy model gives .*'completion'"):
        check_plan(_with_robot(plan, 0, battery_j=battery, energy_used_j=battery[0] - battery[-1]), data)

    # The X corridor at 170 J under last_move: the robot entering X stops there at t_2.
    data = {**x_corridor(170, 2), "energy_horizon": "last_move"}
    plan = _plan(data, "default")
    ends = [r.path[-1] for r in plan.robots]
    index = next(i for i, p in enumerate(ends) if (p.col, p.row) == (0, 0))
    robot = plan.robots[index]
    assert robot.battery_j == pytest.approx([170.0, 10.0, 10.0, 10.0])
    # Its fixed draw charged to the completion instant t_3, as under completion.
    battery = [170.0, 10.0, -10.0, -10.0]
    with pytest.raises(AssertionError, match=r"instant 3: battery .* energy model gives .*'last_move'"):
        check_plan(_with_robot(plan, index, battery_j=battery, energy_used_j=180.0), data)
