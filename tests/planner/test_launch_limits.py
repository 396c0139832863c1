"""Launch limits inside the exact stages (issue 10): the state search and the per-robot RP model
never start more robots at a launch point than its ``max_robots``, and a trial with more robots
than the points take is ruled out before any solve."""

from __future__ import annotations

from typing import Any

from app.planner import parse_scenario, plan_mission
from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import build_instance
from app.planner.exact.robot_model import build_model
from app.planner.exact.solver import SolveOptions, solve
from app.planner.exact.state_search import search
from tests.planner.test_oracle_fleet import at, scenario


def corridor(points: list[dict[str, Any]], available: int = 2) -> dict[str, Any]:
    """A 5 x 1 corridor, 4 instants, everything to explore."""
    return scenario(50, 10, 40, 1.0, {"profile": "wheeled", "available": available}, launch_points=points)


def test_the_state_search_keeps_the_launch_limits() -> None:
    # Both robots would start at the one point, which takes one: no state at all.
    instance = build_instance(
        parse_scenario(corridor([{**at(0), "max_robots": 1}, {**at(4), "max_robots": 1}]))
    )
    team = instance.robots((2,))
    answer = search(instance, team, goal="coverage")
    assert answer is not None and answer.paths is not None
    assert sorted(path[0] for path in answer.paths) == sorted(p.cell for p in instance.launch)
    alone = build_instance(parse_scenario(corridor([{**at(2), "max_robots": 1}])))
    none = search(alone, alone.robots((2,)), goal="coverage")
    assert none is not None and none.paths is None and none.max_explored == 0


def test_the_robot_model_keeps_the_launch_limits() -> None:
    instance = build_instance(parse_scenario(corridor([{**at(2), "max_robots": 1}])))
    bound = exploration_bound(instance)
    model = build_model(instance, instance.robots((2,)), bound, "coverage")
    assert solve(model, SolveOptions(time_limit_s=60), 0.0).status == "infeasible"
    two = build_instance(parse_scenario(corridor([{**at(2), "max_robots": 2}])))
    model = build_model(two, two.robots((2,)), exploration_bound(two), "coverage")
    assert solve(model, SolveOptions(time_limit_s=60), 0.0).status == "optimal"


def test_more_robots_than_the_points_take_are_ruled_out_by_the_limits() -> None:
    # The corridor needs 2 robots from its middle (4 instants: 3 cells each way... 5 cells, two
    # robots), but the one point takes 1: every fleet size is infeasible, the second by the limit.
    data = corridor([{**at(2), "max_robots": 1}])
    data["target_response_time_s"] = 30
    plan = plan_mission(parse_scenario(data))
    assert plan.status == "infeasible"
    assert plan.trials[-1].reason == "launch points: at most 1 robots may start at them, 2 sent"
