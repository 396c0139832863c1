"""Robots already in the field and cells already explored (the core of replanning, issue 10):
the bounds, the state search and the greedy on random joint problems of the independent oracle,
with robots at their own cells and batteries, others sent from launch points, and cells explored
before the first instant.

- The counting bound is valid: never below the most cells the oracle can explore.
- The exact state search finds exactly the oracle's most cells.
- The constructive plan replays (each robot from its own cell or a launch point, its own battery)
  and never explores more than the oracle's most.
"""

from __future__ import annotations

import dataclasses
import random

import pytest

from app.planner import parse_scenario
from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.robots import Robot as PlannerRobot
from app.planner.compile.solution import Solution
from app.planner.exact.robot_model import build_model, robot_paths
from app.planner.exact.solver import SolveOptions, solve
from app.planner.exact.state_search import search
from app.planner.heuristics.greedy import greedy_once
from tests.planner.oracle_fleet import JointProblem, JointSearch
from tests.planner.test_oracle_fleet import at, random_problem_with_doc

SEEDS = range(200)


def _planner_case(seed: int) -> tuple[Instance, tuple[PlannerRobot, ...], JointProblem] | None:
    problem, _, data = random_problem_with_doc(seed)
    launch_cells = [lp.cell for lp in problem.launches]
    if len(set(launch_cells)) != len(launch_cells):
        return None  # the planner takes one launch point per cell
    n = problem.instants
    for robot in problem.robots:
        if robot.battery_j < (n - 1) * problem.kinds[robot.kind].energy.fixed_j:
            return None  # a robot that cannot last: a replan treats it as lost before planning
    data["launch_points"] = [
        {**at(*lp.cell), **({"max_robots": lp.max_robots} if lp.max_robots is not None else {})}
        for lp in problem.launches
    ]
    instance = build_instance(parse_scenario(data))
    index = instance.grid.index
    field = tuple(
        PlannerRobot(r.kind, (index[r.cell],), r.battery_j, robot_id=i + 1)
        for i, r in enumerate(problem.robots)
        if r.cell is not None
    )
    starts = tuple(index[c] for c in launch_cells)
    sent = tuple(
        PlannerRobot(r.kind, starts, instance.kinds[r.kind].energy.battery_j)
        for r in problem.robots
        if r.cell is None
    )
    capacity = instance.launch_capacity
    if capacity is not None and len(sent) > capacity:
        return None  # more robots than the launch points take: the search rules this out first
    sources = {c for robot in field for c in robot.starts} | set(starts)
    instance = dataclasses.replace(
        instance,
        field=field,
        explored_at_start=frozenset(index[c] for c in problem.explored),
        distance=instance.grid.distances_from(*sorted(sources)),
    )
    return instance, field + sent, problem


@pytest.mark.parametrize("seed", SEEDS)
def test_field_robots_against_the_oracle(seed: int) -> None:
    case = _planner_case(seed)
    if case is None:
        pytest.skip("a shared launch cell, a robot that cannot last or too many to launch (never planned)")
    instance, team, problem = case
    most = JointSearch(problem).max_explored()
    n = instance.instants
    bound = exploration_bound(instance)
    assert bound.max_explored(team, n - 1) >= most, "the counting bound is below a plan's coverage"
    exact = search(instance, team, goal="coverage", max_states=10_000_000)
    assert exact is not None and exact.max_explored == most
    if exact.paths is not None:
        plan = Solution.from_paths(instance, exact.paths, exact.robots)
        assert plan.replay.explored_by_instant[-1] == most
    built = greedy_once(instance, team, random.Random(seed), stop_at_target=False)
    greedy = Solution.from_paths(instance, built.paths, team)
    assert greedy.replay.explored_by_instant[-1] <= most


@pytest.mark.parametrize("seed", SEEDS)
def test_field_robots_in_the_rp_model(seed: int) -> None:
    """The per-robot RP model with robots in the field and cells explored before t_1: its most
    cells by t_N is the oracle's, and its plan replays."""
    case = _planner_case(seed)
    if case is None:
        pytest.skip("a shared launch cell, a robot that cannot last or too many to launch (never planned)")
    instance, team, problem = case
    most = JointSearch(problem).max_explored()
    model = build_model(instance, team, exploration_bound(instance), "coverage")
    outcome = solve(model, SolveOptions(time_limit_s=600), 0.0)
    assert outcome.status == "optimal" and outcome.stats.objective is not None
    assert round(outcome.stats.objective) == most
    plan = Solution.from_paths(instance, robot_paths(model, len(team), instance.instants), team)
    assert plan.replay.explored_by_instant[-1] == most


def test_the_cases_hold_field_robots_and_explored_cells() -> None:
    cases = [c for c in (_planner_case(s) for s in SEEDS) if c is not None]
    assert len(cases) >= 80
    assert sum(1 for instance, _, _ in cases if instance.field) >= 40
    assert sum(1 for instance, _, _ in cases if instance.explored_at_start) >= 25
    assert sum(1 for instance, team, _ in cases if any(r.robot_id is None for r in team)) >= 40
