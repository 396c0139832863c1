"""Algorithm 1's bookkeeping: progress, cancellation, time-limited trials."""

from __future__ import annotations

from typing import Any

import pytest

from app.planner import PlanningCanceled, SearchProgress, parse_scenario, plan_mission
from tests.planner.conftest import load_example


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


def test_time_limited_trial_is_unknown_never_infeasible() -> None:
    # R = 2 needs ~a minute to find its first plan; with 1 s per trial it cannot be decided.
    data: dict[str, Any] = load_example("paper-500x500-quadruped")
    data["solver"] = {"time_limit_s": 1.0, "formulation": "paper"}
    data["fleet"]["available"] = 2
    plan = plan_mission(parse_scenario(data))
    outcomes = [t.outcome for t in plan.trials]
    assert outcomes == ["infeasible_by_bound", "unknown"]
    assert plan.status == "unknown"
    assert not plan.feasible and not plan.fleet_size_proven_minimal
    assert plan.fleet_size_lower_bound == 2
    assert "not every fleet size could be ruled out" in plan.message
