"""Replanning against the independent oracle (issue 10): plan a tiny parent mission, report a
state part-way through it (robots where the plan had them, some lost, some batteries lower, the
explored cells as planned or fewer), replan, and compare with :func:`solve_replan`.

The planner must give the oracle's key (robots added, their cost, completion in the replan's
instants) with an added composition the oracle finds optimal, prove it, keep every continuing
robot's id, and start each one at its reported cell with its reported battery.
"""

from __future__ import annotations

import random
from fractions import Fraction
from typing import Any

import pytest

from app.planner import PlannerLimits, ReplanRequest, parse_scenario, plan_mission, replan_mission
from app.planner.types.plan import Plan
from tests.planner.budgets import proving
from tests.planner.invariants import assert_most_cells
from tests.planner.oracle_fleet import replan_most_cells_any_subfleet, solve_replan
from tests.planner.test_fleet_differential import random_mixed

SEEDS = range(80)


def _state(parent: Plan, rng: random.Random) -> tuple[dict[str, Any], dict[str, Any], dict[str, int]]:
    """A report part-way through ``parent``: (the planner's request, the oracle's state, deployed)."""
    n = parent.grid.instants
    k = rng.randrange(n)
    epoch = parent.grid.epoch_s
    robots_req: list[dict[str, Any]] = []
    robots_orc: list[dict[str, Any]] = []
    deployed: dict[str, int] = {}
    for robot in parent.robots:
        name = robot.profile or (parent.profile.name if parent.profile else "")
        deployed[name] = deployed.get(name, 0) + 1
        if rng.random() < 0.25:
            robots_req.append({"robot_id": robot.robot_id, "status": "lost"})
            robots_orc.append({"robot_id": robot.robot_id, "profile": name, "status": "lost"})
            continue
        point = robot.path[k]
        battery = robot.battery_j[k] * rng.choice([1.0, 1.0, 0.8, 0.5])
        where = {"x_m": point.x_m, "y_m": point.y_m}
        robots_req.append({"robot_id": robot.robot_id, "status": "active", **where, "battery_j": battery})
        robots_orc.append(
            {"robot_id": robot.robot_id, "profile": name, "status": "active", **where, "battery_j": battery}
        )
    explored = sorted({(p.col, p.row) for r in parent.robots for p in r.path[: k + 1]})
    if rng.random() < 0.3 and explored:
        explored = rng.sample(explored, rng.randint(0, len(explored)))
    reinforcements = rng.random() < 0.6
    elapsed = k * epoch
    request = {
        "elapsed_s": elapsed,
        "robots": robots_req,
        "explored_cells": [list(c) for c in explored],
        "reinforcements": reinforcements,
    }
    state = {**request, "robots": robots_orc}
    return request, state, deployed


def _key(plan: Plan, objective: str) -> tuple[Fraction, Fraction, int] | None:
    if not plan.feasible or plan.completion_epochs is None or plan.replan is None:
        return None
    added = [r for r in plan.robots if r.robot_id in plan.replan.added]
    costs = {c.profile: Fraction(repr(c.cost_each)) for c in plan.composition or []}
    cost = sum((costs.get(r.profile or "", Fraction(1)) for r in added), Fraction(0))
    robots = Fraction(len(added))
    return (
        (cost, robots, plan.completion_epochs)
        if objective == "cost"
        else (robots, cost, plan.completion_epochs)
    )


STAGES = {"default": PlannerLimits(), "milp": PlannerLimits(exhaustive_max_states=0)}
"""The default stages, and with the state search off (the per-robot RP model decides)."""


@pytest.mark.parametrize("stage", list(STAGES))
@pytest.mark.parametrize("seed", SEEDS)
def test_replans_match_the_oracle(seed: int, stage: str) -> None:
    data = random_mixed(seed)
    parent = plan_mission(parse_scenario(proving(data)))
    if not parent.robots:
        pytest.skip("the parent has no plan with robots to replan")
    rng = random.Random(8_000 + seed)
    request, state, deployed = _state(parent, rng)
    oracle = solve_replan(data, state, deployed)
    request_doc = ReplanRequest.model_validate(request)
    plan = replan_mission(parse_scenario(proving(data)), parent, request_doc, limits=STAGES[stage])
    where = f"seed {seed}: {plan.message}"
    assert plan.grid.instants == oracle.instants, where
    assert plan.replan is not None
    assert set(plan.replan.cannot_last) == set(oracle.treated_as_lost), where
    # Continuing robots start where they were reported, with the reported battery.
    reported = {r["robot_id"]: r for r in request["robots"] if r["status"] == "active"}
    for robot in plan.robots:
        if robot.robot_id in plan.replan.continuing:
            rep = reported[robot.robot_id]
            assert (robot.path[0].x_m, robot.path[0].y_m) == (rep["x_m"], rep["y_m"]), where
            assert robot.battery_j[0] == pytest.approx(rep["battery_j"], abs=1e-6), where  # shown to 6 places
            assert robot.path[0].time_s == pytest.approx(request["elapsed_s"]), where
    check_plan_continues(plan, request)
    if oracle.key is None:
        assert plan.status == "infeasible", where
        assert_most_cells(plan, replan_most_cells_any_subfleet(data, state, deployed), where)
        return
    assert plan.status == "optimal", where
    assert _key(plan, data["fleet"]["objective"]) == oracle.key, where
    added = tuple(c.count for c in plan.composition) if plan.composition else ()
    assert added in oracle.added, where


def check_plan_continues(plan: Plan, request: dict[str, Any]) -> None:
    """Ids: continuing robots keep theirs, added ones are new (after the parent's), lost ones
    are gone; the plan's instants start at elapsed_s."""
    assert plan.replan is not None
    ids = [r.robot_id for r in plan.robots]
    assert len(set(ids)) == len(ids)
    reported = {r["robot_id"] for r in request["robots"]}
    lost = {r["robot_id"] for r in request["robots"] if r["status"] == "lost"}
    assert not lost & set(ids)
    assert set(plan.replan.continuing) <= reported - lost
    assert all(i > max(reported) for i in plan.replan.added)
    assert set(ids) == set(plan.replan.continuing) | set(plan.replan.added) or not plan.robots
    for point in plan.timeline[:1]:
        assert point.time_s == pytest.approx(request["elapsed_s"])


def test_a_replan_of_a_replan_never_reuses_a_lost_robots_id() -> None:
    """A 9 x 1 corridor from its middle: two robots (ids 1 and 2). Robot 2 is lost at 10 s and the
    replan continues robot 1 alone; a replan of that replan at 20 s may send the one robot left
    of the 3, which must be robot 3 (robot 2, lost, was deployed)."""
    data: dict[str, Any] = {
        "name": "middle",
        "area": {"width_m": 90, "height_m": 10},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 45, "y_m": 5},
        "exploration_rate": 1.0,
        "target_response_time_s": 50,
        "fleet": {"profile": "wheeled", "available": 3},
    }
    scenario = parse_scenario(data)
    parent = plan_mission(scenario)
    assert [r.robot_id for r in parent.robots] == [1, 2]

    def active(plan: Plan, robot_id: int, index: int) -> dict[str, Any]:
        robot = next(r for r in plan.robots if r.robot_id == robot_id)
        p = robot.path[index]
        return {
            "robot_id": robot_id,
            "status": "active",
            "x_m": p.x_m,
            "y_m": p.y_m,
            "battery_j": robot.battery_j[index],
        }

    first = replan_mission(
        scenario,
        parent,
        ReplanRequest.model_validate(
            {"elapsed_s": 10, "robots": [active(parent, 1, 1), {"robot_id": 2, "status": "lost"}]}
        ),
    )
    assert [r.robot_id for r in first.robots] == [1]
    assert first.replan is not None and first.replan.deployed == {"wheeled": 2}
    second = replan_mission(
        scenario,
        first,
        ReplanRequest.model_validate(
            {"elapsed_s": 20, "robots": [active(first, 1, 1)], "reinforcements": True}
        ),
    )
    assert second.replan is not None
    assert sorted(r.robot_id for r in second.robots) == [1, 3]
    assert second.replan.added == [3]
