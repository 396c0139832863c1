"""Algorithm 1's bookkeeping: progress, cancellation, trials stopped by a work limit."""

from __future__ import annotations

import copy

import pytest

from app.planner import PlanningCanceled, SearchProgress, parse_scenario, plan_mission
from tests.planner.conftest import load_example
from tests.planner.test_exactness import CASES

CASES_BY_NAME = {data["name"]: data for data, _ in CASES}


def test_progress_reports_each_trial() -> None:
    events: list[SearchProgress] = []
    plan = plan_mission(parse_scenario(load_example("paper-50x50-wheeled")), on_progress=events.append)
    assert [(e.trying_fleet_size, len(e.trials)) for e in events] == [
        (None, 1),  # R=1 ruled out by the time bound
        (None, 2),  # R=2 ruled out by the time bound
        (3, 2),  # solving R=3
        (None, 3),
    ]
    assert events[-1].trials == plan.trials
    assert plan.trials[0].reason == "time: at most 1 + 1 x 8 = 9 cells by t_N, 18 required"


def test_cancel_between_trials_keeps_what_was_found() -> None:
    seen: list[SearchProgress] = []

    def stop() -> bool:
        return len(seen) >= 2  # after R=1 and R=2 are reported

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
    data = copy.deepcopy(dict(CASES_BY_NAME["t33-exact-battery"]))
    data["solver"] = {"time_limit_s": 600, "formulation": "paper", "max_nodes": 1}
    plan = plan_mission(parse_scenario(data))
    last = plan.trials[-1]
    assert last.outcome == "feasible" and last.completion_epochs == 5
    assert last.reason.endswith("not proven optimal (node limit of 1 reached)")
    assert plan.status == "feasible" and plan.fleet_size == 3
