"""Re-routing a plan (app/planner/heuristics/improve.py): every plan it keeps is legal and keeps
its batteries, it is never worse than the plan it started from, it finds known optima from a
plan that does nothing, and work (not time) decides what it returns."""

from __future__ import annotations

import itertools
import random

import pytest

from app.planner import SearchProgress, parse_scenario, plan_mission
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import Solution
from app.planner.heuristics.greedy import greedy_once
from app.planner.heuristics.improve import improve
from app.planner.types.limits import PlannerLimits
from bench.frontier_cases import family_t2, random_blocked, small_battery_j
from bench.frontier_cases import scenario as frontier_scenario
from bench.instances import grid_scenario
from tests.planner.invariants import check_plan, check_trials_monotone
from tests.planner.test_construct import CASES


def _rank(instance: Instance, plan: Solution) -> tuple[int, int]:
    """Reaching K first, then the earliest completion; else the most cells explored."""
    explored = plan.replay.explored_by_instant
    if explored[-1] >= instance.required_cells:
        return 1, -plan.completion_epochs
    return 0, explored[-1]


def _check_legal(instance: Instance, team: tuple[Robot, ...], plan: Solution) -> None:
    grid = instance.grid
    assert len(plan.paths) == len(team)
    for path, robot in zip(plan.paths, team, strict=True):
        assert len(path) == instance.instants and path[0] in robot.starts
        for a, b in itertools.pairwise(path):
            assert a == b or b in grid.neighbours[a]
    assert plan.battery_ok
    for series in plan.replay.battery_j:
        assert min(series) >= -1e-6


@pytest.mark.parametrize("data", CASES, ids=[c["name"] for c in CASES])
@pytest.mark.parametrize("robots", [1, 3, 6])
def test_an_improved_plan_is_legal_and_never_worse(data: dict, robots: int) -> None:  # type: ignore[type-arg]
    instance = build_instance(parse_scenario(data))
    team = instance.robots((robots,))
    start = greedy_once(instance, team, random.Random(3), stop_at_target=True)
    before = Solution.from_paths(instance, start.paths, team)
    improved = improve(instance, team, start.paths, seed=0, max_work=300_000)
    _check_legal(instance, team, improved.solution)
    assert _rank(instance, improved.solution) >= _rank(instance, before)
    assert improved.moves > 0 and improved.work >= 300_000  # no lower bound given: all the work is spent


def test_robots_that_stay_are_routed_to_the_optimum() -> None:
    """A 1 x 8 corridor from its west end, every cell to explore: one robot needs 7 moves, and a
    plan that stays all along is re-routed into the corridor's walk."""
    instance = build_instance(
        parse_scenario(grid_scenario("corridor", 8, 1, 10, available=1, exploration_rate=1.0))
    )
    team = instance.robots((1,))
    staying = [[instance.start] * instance.instants]
    assert Solution.from_paths(instance, staying, team).replay.explored_by_instant[-1] == 1
    improved = improve(instance, team, staying, seed=0, max_work=100_000, completion_lower_bound=7)
    assert improved.solution.completion_epochs == 7
    assert improved.solution.paths[0][:8] == list(range(8))
    assert improved.improvements >= 1


def test_an_open_field_is_split_between_two_robots() -> None:
    """4 x 2 cells from a corner with 8-connected moves, all 8 to explore: two robots explore at
    most 1 + 2t cells by instant t, so 4 epochs is the bound, and two robots that stay are
    re-routed to meet it."""
    instance = build_instance(
        parse_scenario(grid_scenario("field", 4, 2, 8, available=2, exploration_rate=1.0))
    )
    team = instance.robots((2,))
    staying = [[instance.start] * instance.instants for _ in team]
    improved = improve(instance, team, staying, seed=1, max_work=500_000, completion_lower_bound=4)
    _check_legal(instance, team, improved.solution)
    assert improved.solution.completion_epochs == 4


def test_work_not_time_decides_the_plan() -> None:
    data = CASES[3]
    instance = build_instance(parse_scenario(data))
    team = instance.robots((6,))
    start = greedy_once(instance, team, random.Random(5), stop_at_target=True)
    first = improve(instance, team, start.paths, seed=4, max_work=400_000)
    again = improve(instance, team, start.paths, seed=4, max_work=400_000)
    assert first.solution.paths == again.solution.paths and first.work == again.work
    unchanged = improve(instance, team, start.paths, seed=4, max_work=0)
    assert unchanged.solution.paths == start.paths and unchanged.moves == 0


# The search's improvement phase (app/planner/fleet/search.py, improve_answer). Exact models are
# kept out (max_exact_binaries=1) and the constructive plan to one greedy run, so that the answer
# rests on the constructive plans and the bounds, as at the scale of issue 20.
BEYOND_EXACT = {"max_exact_binaries": 1, "construct_restarts": 1}


# The descent (app/planner/fleet/search.py, descend) runs where the trials would build exact
# models; HiGHS is held to one node (a work limit), so the trials cannot close what it leaves.
ONE_NODE = {"max_nodes": 1}
QUICK_GREEDY = {"construct_restarts": 1}


def test_the_descent_reaches_the_minimum_before_any_trial() -> None:
    """8 x 8 cells, 90 % in 13 epochs: the bounds rule out 3 robots, one greedy run of 4 misses K
    and 5 succeed, so the constructive trials answer 5 (and, measured, the exact trials held to
    one node take 43 s to answer 5 too). The descent re-routes the 5-robot plan less its least
    useful robot to K with 4 before the first trial starts, at the counting bound: 4 is then
    proven minimal and its completion optimal, and the trial of 4 starts from it."""
    data = grid_scenario("s5", 8, 8, 14, obstacle_fraction=0.1, seed=5, exploration_rate=0.9, available=12)
    before = plan_mission(parse_scenario(data), limits=PlannerLimits(**BEYOND_EXACT, improve_work=0))
    assert before.fleet_size == 5
    assert [(t.fleet_size, t.outcome) for t in before.trials][-2:] == [(4, "unknown"), (5, "feasible")]
    seen: list[tuple[int | None, int | None]] = []

    def on_progress(progress: SearchProgress) -> None:
        seen.append((progress.trying_fleet_size, progress.best.fleet_size if progress.best else None))

    scenario = parse_scenario({**data, "solver": ONE_NODE})
    limits = PlannerLimits(**QUICK_GREEDY, improve_work=1_000_000)
    after = plan_mission(scenario, limits=limits, on_progress=on_progress)
    check_plan(after, data)
    check_trials_monotone(after)
    assert after.status == "optimal" and after.fleet_size == 4
    assert (
        after.trials[-1].fleet_size == 4
        and "re-routed plan found before the trial" in after.trials[-1].reason
    )
    assert all(t.fleet_size < 4 and t.outcome == "infeasible_by_bound" for t in after.trials[:-1])
    first_trial = next(i for i, (trying, _) in enumerate(seen) if trying is not None)
    assert [best for _, best in seen[:first_trial]][-1] == 4, seen


def test_no_plan_is_not_the_answer_when_re_routing_finds_one() -> None:
    """The same 8 x 8 cells with exactly 4 robots available: one greedy run of 4 misses K, so
    the search alone ends with no plan; re-routing that run reaches K with the 4."""
    data = grid_scenario("s5", 8, 8, 14, obstacle_fraction=0.1, seed=5, exploration_rate=0.9, available=4)
    scenario = parse_scenario(data)
    before = plan_mission(scenario, limits=PlannerLimits(**BEYOND_EXACT, improve_work=0))
    assert before.fleet_size is None and before.trials[-1].outcome == "unknown"
    after = plan_mission(scenario, limits=PlannerLimits(**BEYOND_EXACT, improve_work=1_000_000))
    check_plan(after, data)
    assert after.fleet_size == 4 and after.status in ("optimal", "feasible")
    assert "re-routed" in after.trials[-1].reason


def test_a_greedy_run_short_of_k_is_re_routed_before_the_trials() -> None:
    """The frontier's t2-16: 10 x 10 open cells from a corner, 90 % in 19 epochs, exactly the 5
    quadrupeds the counting bound asks for. The greedy run of 5 misses K (below, the trials kept
    to constructive plans), and the exact trial of 5 finds no plan within the frontier's 30 s
    (measured: HiGHS's root node alone takes 120 s), so the search alone ends without one.
    Re-routing the greedy run before the first trial reaches K at the counting bound on
    completion: 5 robots, proven minimal and optimal, and no MILP is solved."""
    data = next(case.scenario for case in family_t2() if case.name.startswith("t2-16-"))
    scenario = parse_scenario(data)
    before = plan_mission(scenario, limits=PlannerLimits(**BEYOND_EXACT, improve_work=0))
    assert before.fleet_size is None and before.trials[-1].fleet_size == 5
    assert before.trials[-1].outcome == "unknown"
    after = plan_mission(scenario, limits=PlannerLimits(**QUICK_GREEDY))
    check_plan(after, data)
    check_trials_monotone(after)
    assert after.status == "optimal" and after.fleet_size == 5
    assert after.completion_epochs == after.trials[-1].completion_lower_bound_epochs
    assert "re-routed plan found before the trial" in after.trials[-1].reason


def test_one_robot_fewer_from_the_plan_of_one_more() -> None:
    """6 x 5 open cells (30: small enough for the exact state search, so no descent), 90 % in 7
    epochs, with the exact methods kept out: the greedy runs give 6 robots. After the trials, the
    answer's plan less its least useful robot is re-routed to K, twice: 4 robots, at the counting
    bound, so proven minimal and optimal."""
    data = grid_scenario("f", 6, 5, 8, seed=0, exploration_rate=0.9, available=12)
    scenario = parse_scenario(data)
    small = {**BEYOND_EXACT, "exhaustive_max_states": 0}
    before = plan_mission(scenario, limits=PlannerLimits(**small, improve_work=0))
    assert before.fleet_size == 6
    after = plan_mission(scenario, limits=PlannerLimits(**small, improve_work=1_000_000))
    check_plan(after, data)
    check_trials_monotone(after)
    assert after.status == "optimal" and after.fleet_size == 4
    assert "the plan of 5 robots less the one exploring least" in after.trials[-1].reason


def test_the_answer_is_re_routed_to_its_lower_bound() -> None:
    """14 x 10 quadruped cells with obstacles, 60 %: the constructive plan of the minimal fleet
    ends above the counting bound on completion; re-routing brings it down to the bound, which
    proves it optimal."""
    data = grid_scenario(
        "s1",
        14,
        10,
        50,
        profile="quadruped",
        obstacle_fraction=0.15,
        seed=1,
        exploration_rate=0.6,
        available=12,
    )
    scenario = parse_scenario(data)
    before = plan_mission(scenario, limits=PlannerLimits(**BEYOND_EXACT, improve_work=0))
    after = plan_mission(scenario, limits=PlannerLimits(**BEYOND_EXACT, improve_work=2_000_000))
    check_plan(after, data)
    assert before.status == "feasible" and after.status == "optimal"
    assert after.fleet_size == before.fleet_size
    assert after.completion_epochs is not None and before.completion_epochs is not None
    assert after.completion_epochs < before.completion_epochs
    assert after.completion_epochs == after.trials[-1].completion_lower_bound_epochs
    assert "re-routed" in after.trials[-1].reason


def test_progress_shows_the_completion_narrowing_toward_its_bound() -> None:
    """16 x 16 cells (10 % blocked), 60 instants, 20 kJ wheeled batteries: the constructive plan
    of the 3 robots completes in 56 epochs, re-routing brings it to its bound of 53. Each plan on
    the way that completes earlier is reported as the best so far, with its lower bound, not
    only the final one."""
    rng = random.Random(1)
    data = frontier_scenario(
        "narrowing",
        16,
        16,
        instants=60,
        start=(0, 0),
        blocked=random_blocked(16, 16, 0.1, (0, 0), rng),
        profile=small_battery_j(20_000),
        exploration_rate=0.7,
        available=30,
    )
    scenario = parse_scenario(data)
    reports: list[tuple[int, int, int | None]] = []

    def on_progress(progress: SearchProgress) -> None:
        if progress.best is not None:
            best = progress.best
            reports.append((best.fleet_size, best.completion_epochs, best.completion_lower_bound_epochs))

    before = plan_mission(scenario, limits=PlannerLimits(**BEYOND_EXACT, improve_work=0))
    after = plan_mission(
        scenario, limits=PlannerLimits(**BEYOND_EXACT, improve_work=2_000_000), on_progress=on_progress
    )
    check_plan(after, data)
    assert before.completion_epochs is not None and after.completion_epochs is not None
    assert before.completion_epochs - after.completion_epochs >= 2
    completions = [c for size, c, _ in reports if size == after.fleet_size]
    assert completions == sorted(completions, reverse=True)
    gained = {c for c in completions if after.completion_epochs <= c < before.completion_epochs}
    assert after.completion_epochs in gained and len(gained) >= 2, (before.completion_epochs, completions)
    assert reports[-1][1:] == (after.completion_epochs, after.completion_lower_bound_epochs)
