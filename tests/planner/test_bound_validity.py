"""Every lower bound is valid and every constructive plan obeys the invariants.

Against the exhaustive oracle on the tiny grids of ``test_exactness``: for every fleet size R,
the counting bounds never rule out what the oracle achieves, the completion lower bound and the
flow relaxation never exceed the oracle's optimum, and the constructive plan for R robots passes
every invariant check of the core issue."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from app.planner import parse_scenario
from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import build_instance
from app.planner.compile.solution import Solution
from app.planner.exact.flow_model import build_flow_model
from app.planner.exact.solver import SolveOptions, solve
from app.planner.fleet.strategies import feasible_trial
from app.planner.heuristics.greedy import construct
from app.planner.output.assemble import assemble_plan
from app.planner.types.plan import Trial
from tests.planner.invariants import check_plan
from tests.planner.oracle import build_spec, max_explored_cells, min_completion_epochs
from tests.planner.test_exactness import PARAMS, SLOW

CASES = [p for p in PARAMS if p.id not in SLOW]


@pytest.mark.parametrize(("data", "expected"), CASES)
def test_bounds_never_exceed_the_oracle(data: dict[str, Any], expected: Any) -> None:
    scenario = parse_scenario(data)
    instance = build_instance(scenario)
    bound = exploration_bound(instance)
    spec = build_spec(data)
    last = instance.instants - 1
    for robots in range(1, scenario.fleet.available + 1):
        best = max_explored_cells(spec, robots)
        assert bound.max_explored(robots, last) >= best, f"R={robots}: explored bound below oracle"
        optimum = min_completion_epochs(data, robots)
        lb = bound.completion_lower_bound(robots, instance.required_cells)
        if optimum is None:
            continue
        assert lb is not None and lb <= optimum, f"R={robots}: completion bound {lb} > {optimum}"
        relaxation = build_flow_model(instance, robots, bound, "completion")
        outcome = solve(relaxation, SolveOptions(time_limit_s=600), 0.0)  # never reached
        assert outcome.status == "optimal"
        assert outcome.stats.objective is not None
        assert outcome.stats.objective <= optimum + 1e-6, f"R={robots}: relaxation above optimum"


@pytest.mark.parametrize(("data", "expected"), CASES)
def test_constructive_plans_pass_the_invariants(data: dict[str, Any], expected: Any) -> None:
    for robots in range(1, data["fleet"]["available"] + 1):
        # A fleet of exactly R robots, so that a best-effort plan uses all of them.
        data_r = copy.deepcopy(data)
        data_r["fleet"]["available"] = robots
        instance = build_instance(parse_scenario(data_r))
        built = construct(instance, robots, seed=robots)
        solution = Solution.from_paths(instance, built.paths)
        team = instance.robots((robots,))
        trial = (
            feasible_trial(instance, team, solution, 0, 0.0, None, "constructive plan")
            if built.reached_target
            else Trial(fleet_size=robots, outcome="unknown", reason="constructive plan only")
        )
        plan = assemble_plan(
            instance,
            [trial],
            trial if built.reached_target else None,
            solution if built.reached_target else None,
            minimal=robots == 1,
            fleet_lower_bound=1,
            best_effort=None if built.reached_target else solution,
            coverage_upper_bound=None,
            wall_time_s=0.0,
        )
        assert solution.replay.explored_by_instant == built.explored_by_instant
        check_plan(plan, data_r)
