"""Work limits instead of wall-clock budgets: the same scenario, seed and limits give the same plan,
paths included, on any machine; each limit stops exactly the work it counts."""

from __future__ import annotations

import copy
import random
from typing import Any

import pytest

import app.planner.heuristics.greedy as construct_module
from app.planner import PlannerLimits, parse_scenario, plan_mission
from app.planner.compile.instance import build_instance
from app.planner.exact.state_search import _StateSearch, search
from app.planner.heuristics.greedy import construct
from app.planner.types.plan import Plan
from app.planner.types.stopping import Stopper
from bench.instances import grid_scenario
from tests.planner.invariants import check_plan, check_trials_monotone
from tests.planner.test_energy_binding_regressions import FUZZ350, FUZZ473
from tests.planner.test_exactness import CASES

CASES_BY_NAME = {data["name"]: data for data, _ in CASES}

# 20 x 20 cells, 10% obstacles: its flow model is above max_exact_binaries, so the answer rests on
# the constructive plan, whose greedy does not reach the counting bound (it restarts).
GREEDY_ONLY = grid_scenario("20x20-10pct", 20, 20, 60, obstacle_fraction=0.1, seed=21, time_limit_s=600)


def _case(name: str, **solver: Any) -> dict[str, Any]:
    data = copy.deepcopy(CASES_BY_NAME[name])
    data["solver"].update(solver)
    return data


def _without_timings(plan: Plan) -> dict[str, Any]:
    """The plan as JSON, without the measured times (the only numbers a clock may change)."""
    doc = plan.model_dump()
    doc.pop("wall_time_s")
    for trial in doc["trials"]:
        trial.pop("solve_time_s")
        if trial["solver"] is not None:
            trial["solver"].pop("wall_time_s")
            trial["solver"].pop("build_time_s")
    return doc


DETERMINISM = [
    pytest.param(GREEDY_ONLY, PlannerLimits(construct_work=30_000), id="greedy-work-limit"),
    pytest.param(GREEDY_ONLY, PlannerLimits(construct_restarts=3), id="greedy-restarts"),
    pytest.param(_case("t43-b285"), PlannerLimits(exhaustive_max_states=50), id="state-search-limit"),
    # R = 2 ends at the node limit without a plan, R = 3 is solved within it.
    pytest.param(_case("t33-bs-r2-infeasible", formulation="paper", max_nodes=1), None, id="node-limit"),
]


@pytest.mark.parametrize(("data", "limits"), DETERMINISM)
def test_same_scenario_seed_and_limits_give_the_same_plan(
    data: dict[str, Any], limits: PlannerLimits | None
) -> None:
    first = plan_mission(parse_scenario(data), limits=limits)
    second = plan_mission(parse_scenario(data), limits=limits)
    assert _without_timings(first) == _without_timings(second)
    assert first.robots and first.time_limit_reached is False
    check_plan(first, data)
    check_trials_monotone(first)


def test_the_greedy_work_limit_is_what_stops_the_restarts() -> None:
    """Precondition of the determinism case above: the limit, not the target, ends the greedy."""
    instance = build_instance(parse_scenario(GREEDY_ONLY))
    unlimited = construct(instance, 5, max_restarts=64)
    limited = construct(instance, 5, max_restarts=64, max_work=30_000)
    assert unlimited.runs == 64
    assert 1 < limited.runs < 64 and limited.work >= 30_000
    # The same runs but the last one had used less than the budget: no run starts after it.
    before_last = construct(instance, 5, max_restarts=limited.runs - 1)
    assert before_last.work < 30_000


@pytest.fixture
def greedy_runs(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts greedy runs (one entry per run, its fleet size)."""
    runs: list[int] = []
    original = construct_module.greedy_once

    def counting(instance: Any, robots: Any, *args: Any, **kwargs: Any) -> Any:
        runs.append(robots if isinstance(robots, int) else len(robots))
        return original(instance, robots, *args, **kwargs)

    monkeypatch.setattr(construct_module, "greedy_once", counting)
    return runs


@pytest.mark.parametrize(
    "limits",
    [PlannerLimits(construct_restarts=1), PlannerLimits(construct_work=1)],
    ids=["construct_restarts=1", "construct_work=1"],
)
def test_one_greedy_run_per_fleet_size(limits: PlannerLimits, greedy_runs: list[int]) -> None:
    plan = plan_mission(parse_scenario(GREEDY_ONLY), limits=limits)
    tried = [t.fleet_size for t in plan.trials if t.outcome != "infeasible_by_bound"]
    assert tried and greedy_runs == tried


def test_default_limits_restart_the_greedy(greedy_runs: list[int]) -> None:
    plan = plan_mission(parse_scenario(GREEDY_ONLY))
    tried = [t.fleet_size for t in plan.trials if t.outcome != "infeasible_by_bound"]
    assert len(greedy_runs) > len(tried)


def test_state_search_limit_gives_way_to_the_milp_with_the_same_answer() -> None:
    data = _case("t43-b285")
    exact = plan_mission(parse_scenario(data))
    milp = plan_mission(parse_scenario(data), limits=PlannerLimits(exhaustive_max_states=5))
    # The search looks only for plans completing before the constructive plan's 4 epochs.
    assert exact.trials[-1].reason == (
        "optimal: completion 4 epochs (exhaustive search over joint states: none completes before 4 epochs)"
    )
    assert milp.trials[-1].reason == "optimal: completion 4 epochs (RP MILP from the best plan)"
    for plan in (exact, milp):
        assert (plan.status, plan.fleet_size, plan.completion_epochs) == ("optimal", 3, 4)
        check_plan(plan, data)


def test_state_search_stops_mid_layer_at_its_limit() -> None:
    instance = build_instance(parse_scenario(FUZZ350))  # the full search examines ~200,000
    limited = _StateSearch(instance, instance.robots((3,)), "coverage", 20_000, Stopper())
    assert limited.run() is None
    assert limited.examined == 20_001  # counted state by state, not layer by layer
    assert search(instance, 3, goal="coverage", max_states=20_000) is None


def test_coverage_search_from_a_known_plan() -> None:
    """Starting from the coverage of a plan at hand prunes more and proves the same optimum."""
    instance = build_instance(parse_scenario(FUZZ473))  # 3 robots explore at most 8 cells
    better = search(instance, 3, goal="coverage", known_coverage=7)
    assert better is not None and better.max_explored == 8 and better.paths is not None
    same = search(instance, 3, goal="coverage", known_coverage=8)
    assert same is not None and same.max_explored == 8 and same.paths is None


def test_greedy_runs_count_their_work() -> None:
    instance = build_instance(parse_scenario(GREEDY_ONLY))
    a = construct_module.greedy_once(instance, 5, random.Random(3), stop_at_target=True)
    b = construct_module.greedy_once(instance, 5, random.Random(3), stop_at_target=True)
    assert a == b and a.work > 5 * (instance.instants - 1)  # at least one unit per robot transition
