"""Algorithm 1's bookkeeping: progress, cancellation, trials stopped by a work limit."""

from __future__ import annotations

import copy

import pytest

from app.planner import PlannerLimits, PlanningCanceled, SearchProgress, parse_scenario, plan_mission
from tests.conftest import quadruped_block
from tests.planner.conftest import load_example
from tests.planner.invariants import check_plan
from tests.planner.test_exactness import CASES

CASES_BY_NAME = {data["name"]: data for data, _ in CASES}


def test_progress_reports_each_trial() -> None:
    events: list[SearchProgress] = []
    plan = plan_mission(parse_scenario(load_example("paper-50x50-wheeled")), on_progress=events.append)
    assert [(e.trying_fleet_size, len(e.trials)) for e in events] == [
        (None, 0),  # the quick greedy pass found a plan with 3 robots
        (None, 1),  # R=1 ruled out by the time bound
        (None, 2),  # R=2 ruled out by the time bound
        (3, 2),  # solving R=3
        (None, 3),
    ]
    assert events[-1].trials == plan.trials
    # The best plan so far is shown from the first report on (fleet sizes 1 and 2 fall to the
    # counting bounds, so 3 is already the lower bound).
    for event in events:
        assert event.best is not None
        assert (event.best.fleet_size, event.best.fleet_size_lower_bound) == (3, 3)
        assert (event.best.completion_epochs, event.best.completion_lower_bound_epochs) == (6, 6)
        assert event.best.completion_s == 60.0
    assert plan.trials[0].reason == "time: at most 1 + 1 x 8 = 9 cells by t_N, 18 required"


def test_cancel_between_trials_keeps_what_was_found() -> None:
    seen: list[SearchProgress] = []

    def stop() -> bool:
        return sum(1 for e in seen if e.trials) >= 2  # after R=1 and R=2 are reported

    with pytest.raises(PlanningCanceled) as info:
        plan_mission(
            parse_scenario(load_example("paper-50x50-wheeled")),
            on_progress=seen.append,
            should_stop=stop,
        )
    assert [t.fleet_size for t in info.value.trials] == [1, 2]
    assert all(t.outcome == "infeasible_by_bound" for t in info.value.trials)


def test_node_limited_trial_is_unknown_never_infeasible() -> None:
    # With one branch-and-bound node HiGHS neither finds a plan for R = 2 nor proves it
    # infeasible; a work limit, so the outcome is the same on any machine.
    data = copy.deepcopy(dict(CASES_BY_NAME["t33-bs-r2-infeasible"]))
    data["solver"] = {"time_limit_s": 600, "formulation": "paper", "max_nodes": 1}
    plan = plan_mission(parse_scenario(data))
    assert [t.outcome for t in plan.trials] == ["infeasible_by_bound", "unknown", "optimal"]
    unknown = plan.trials[1]
    assert unknown.reason == (
        "node limit of 1 reached with neither a plan nor a proof of infeasibility (RP model)"
    )
    assert unknown.solver is not None and unknown.solver.status == "stopped_no_solution"
    assert plan.status == "feasible" and plan.fleet_size == 3
    assert not plan.fleet_size_proven_minimal and plan.fleet_size_lower_bound == 2
    assert "Not proven minimal: fleet sizes 2..2 are undecided" in plan.message
    assert plan.time_limit_reached is False


def test_node_limited_plan_is_feasible_with_the_limit_named() -> None:
    # Without the state search, the per-robot MILP starts from the constructive plan (5 epochs)
    # and one node does not prove the optimum of 4.
    data = copy.deepcopy(dict(CASES_BY_NAME["t44-b365"]))
    data["solver"] = {"time_limit_s": 600, "formulation": "default", "max_nodes": 1}
    plan = plan_mission(parse_scenario(data), limits=PlannerLimits(exhaustive_max_cells=0))
    last = plan.trials[-1]
    assert last.outcome == "feasible" and last.completion_epochs == 5
    assert last.reason.endswith("not proven optimal (node limit of 1 reached)")
    assert plan.status == "feasible" and plan.fleet_size == 3


def test_the_deadline_answers_with_the_best_plan_so_far(monkeypatch: pytest.MonkeyPatch) -> None:
    """Anytime: the quick greedy pass finds a plan for 20 robots where the bounds leave 19 open;
    when the time budget ends the search right after it, that plan is the answer, not proven
    minimal. The clock is a fake that jumps past the deadline once the first plan is reported,
    so no real time decides anything."""
    from app.planner.types import stopping

    data = quadruped_block()
    now = [0.0]
    monkeypatch.setattr(stopping.time, "monotonic", lambda: now[0])
    seen: list[SearchProgress] = []

    def progress(event: SearchProgress) -> None:
        seen.append(event)
        if event.best is not None:
            now[0] = 10.0  # past the deadline from here on

    plan = plan_mission(parse_scenario(data), on_progress=progress, deadline=5.0)
    first = seen[0].best
    # The transit bound leaves 19 robots open (see test_transit_bound); one greedy run per size
    # finds a plan only with more.
    assert first is not None and first.fleet_size_lower_bound == 19 < first.fleet_size
    assert plan.time_limit_reached
    assert plan.status == "feasible" and plan.feasible
    assert (plan.fleet_size, plan.fleet_size_lower_bound) == (first.fleet_size, 19)
    assert not plan.fleet_size_proven_minimal
    assert plan.completion_epochs == first.completion_epochs
    assert [t.fleet_size for t in plan.trials] == [*range(1, 19), first.fleet_size]
    assert all(t.outcome == "infeasible_by_bound" for t in plan.trials[:18])
    assert plan.trials[-1].outcome == "feasible"
    assert f"19..{first.fleet_size - 1} are undecided" in plan.message
    assert len(plan.robots) == first.fleet_size
    check_plan(plan, data)
