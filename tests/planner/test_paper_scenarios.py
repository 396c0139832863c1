"""The paper's evaluation (Sec. VI): 3, 3, 1 and 2 robots, proven."""

from __future__ import annotations

import json

import pytest

from app.planner import parse_scenario, plan_mission
from tests.planner.conftest import EXAMPLES, load_example

EXPECTED = json.loads((EXAMPLES / "paper-expected.json").read_text())

# Completion times: the counting lower bound ceil((K - 1) / R) (time) or, for the quadruped on
# 500x500 m, the energy bound (9 exploring moves per robot) is reached by the optimum.
COMPLETION = {
    "paper-50x50-wheeled": 6,  # K = 18, R = 3: ceil(17 / 3)
    "paper-50x50-quadruped": 6,
    "paper-500x500-wheeled": 17,  # K = 18, R = 1: 17 new cells, one per epoch
    "paper-500x500-quadruped": 9,  # R = 2, each robot affords at most 9 exploring moves
}


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["default", "paper"])
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_paper_fleet_sizes(name: str, formulation: str) -> None:
    data = load_example(name)
    # A generous time limit: the answer comes from proofs, never from the clock. The paper
    # formulation needs about a minute of HiGHS (100 nodes) on the 500x500 m quadruped (R = 2),
    # more on a loaded machine: the limit is far above that so that a proof decides.
    data["solver"] = {"formulation": formulation, "time_limit_s": 3600}
    plan = plan_mission(parse_scenario(data))
    assert plan.fleet_size == EXPECTED[name]["fleet_size"]
    assert plan.status == "optimal"
    assert plan.fleet_size_proven_minimal
    assert plan.completion_epochs == COMPLETION[name]
    assert plan.completion_s == COMPLETION[name] * plan.grid.epoch_s
    assert [t.fleet_size for t in plan.trials] == list(range(1, plan.fleet_size + 1))
    assert all(t.outcome in ("infeasible", "infeasible_by_bound") for t in plan.trials[:-1])
    assert plan.grid.required_cells == 18
    assert plan.explored_cells >= 18
    from tests.planner.invariants import check_plan, check_trials_monotone

    check_plan(plan, load_example(name))
    check_trials_monotone(plan)
