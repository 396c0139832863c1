"""Re-solving one robot of a plan by the RP model with the others fixed
(app/planner/exact/region.py, and its stage in the default trial): the re-solved robot's plan
is the best over every path it could take (checked by enumeration against the planner's own
replay), the other robots keep their paths, the plan never gets worse, and on the frontier case
where the whole-team models spend the budget, it proves the optimum."""

from __future__ import annotations

import itertools
import random

from app.planner import parse_scenario, plan_mission
from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.solution import Solution
from app.planner.exact.region import resolve_robots
from app.planner.exact.solver import SolveOptions
from app.planner.heuristics.greedy import greedy_once
from app.planner.types.stopping import Stopper
from bench.frontier_cases import family_t2, small_battery
from bench.instances import grid_scenario
from tests.planner.invariants import check_plan, check_trials_monotone

OPTIONS = SolveOptions(time_limit_s=600.0, mip_rel_gap=0.0, threads=1, max_nodes=None)


def _walks(instance: Instance) -> list[list[int]]:
    """Every path of the horizon from the start (a move to a neighbour or a stay each epoch)."""
    grid, n = instance.grid, instance.instants
    walks = [[instance.start]]
    for _ in range(n - 1):
        walks = [[*w, j] for w in walks for j in [w[-1], *grid.neighbours[w[-1]]]]
    return walks


def _completion(instance: Instance, paths: list[list[int]], team: tuple) -> int | None:  # type: ignore[type-arg]
    plan = Solution.replayed(instance, paths, team)
    if not plan.battery_ok or plan.replay.explored_by_instant[-1] < instance.required_cells:
        return None
    return plan.completion_epochs


def test_the_re_solved_robot_takes_its_best_path_given_the_others() -> None:
    """3 x 3 cells from a corner, 7 instants, two robots whose batteries pay for the fixed draw
    and 4 exploring side moves, all 9 cells to explore. Robot 1 sweeps one side by instant 4;
    robot 0 waits 2 epochs before sweeping the other (completion 6). Re-solving robot 0 (the
    first of the two, which explore as many cells each) gives the completion of the best of its
    paths with robot 1 fixed, found by enumerating them all and replaying each (eq. 8): 4."""
    data = grid_scenario("region", 3, 3, 7, profile=small_battery(4, 7), exploration_rate=1.0, available=2)
    instance = build_instance(parse_scenario(data))
    team = instance.robots((2,))
    cell = instance.grid.index
    sweep = [cell[c] for c in [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (2, 2), (2, 2)]]
    late = [cell[c] for c in [(0, 0), (0, 0), (0, 0), (0, 1), (0, 2), (1, 2), (1, 1)]]
    plan = Solution.replayed(instance, [late, sweep], team)
    assert plan.battery_ok and plan.completion_epochs == 6
    enumerated = min(
        done for walk in _walks(instance) if (done := _completion(instance, [walk, sweep], team)) is not None
    )
    assert enumerated == 4
    resolved = resolve_robots(
        instance, plan, exploration_bound(instance), 0, OPTIONS, Stopper(), max_robots=1
    )
    assert resolved.solves == 1 and resolved.improvements == 1
    assert resolved.solution.paths[1] == sweep
    assert resolved.solution.completion_epochs == enumerated
    assert resolved.solution.battery_ok


def test_re_solving_never_makes_a_plan_worse() -> None:
    """A greedy plan of 4 quadrupeds on the frontier's t2-18 (10 x 10 cells, 20 % blocked)
    re-solved robot by robot: the completion never later, the plan legal and within its
    batteries, no more robots changed than plans kept, and the same answer twice (the count of
    solves decides it)."""
    data = next(case.scenario for case in family_t2() if case.name.startswith("t2-18-"))
    instance = build_instance(parse_scenario(data))
    team = instance.robots((4,))
    built = greedy_once(instance, team, random.Random(0), stop_at_target=True)
    assert built.reached_target
    start = Solution.from_paths(instance, built.paths, team)
    bound = exploration_bound(instance)
    resolved = resolve_robots(instance, start, bound, 0, OPTIONS, Stopper(), max_robots=2)
    assert resolved.solves == 2
    assert resolved.solution.completion_epochs <= start.completion_epochs
    assert resolved.solution.battery_ok
    assert resolved.solution.replay.explored_by_instant[-1] >= instance.required_cells
    changed = [r for r in range(4) if resolved.solution.paths[r] != start.paths[r]]
    assert len(changed) <= resolved.improvements
    for path in resolved.solution.paths:
        assert path[0] == instance.start
        for a, b in itertools.pairwise(path):
            assert a == b or b in instance.grid.neighbours[a]
    again = resolve_robots(instance, start, bound, 0, OPTIONS, Stopper(), max_robots=2)
    assert again.solution.paths == resolved.solution.paths


def test_the_stage_proves_the_optimum_where_the_whole_team_models_run_out_of_time() -> None:
    """The frontier's t2-18 (3 quadrupeds, 10 x 10 cells, 20 % blocked, 70 % in 19 epochs): the
    flow relaxation spent the 30 s budget at 19 epochs against a bound of 18 (measured); one
    robot re-planned with the others fixed completes in 18, the counting bound, so the trial is
    proven optimal without the whole-team models."""
    data = next(case.scenario for case in family_t2() if case.name.startswith("t2-18-"))
    plan = plan_mission(parse_scenario(data))
    check_plan(plan, data)
    check_trials_monotone(plan)
    assert plan.status == "optimal" and plan.fleet_size == 3 and plan.completion_epochs == 18
    assert "re-planned by the RP model, the others fixed" in plan.trials[-1].reason
