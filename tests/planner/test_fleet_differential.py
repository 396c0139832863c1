"""Mixed fleets and launch points: the planner against the independent oracle of
:mod:`tests.planner.oracle_fleet` on seeded random tiny scenarios (issue 10).

Each scenario has two robot kinds (two batteries of the ``tiny`` profile, or ``wheeled``), costs
that make the two objectives disagree now and then, and a start or one to three launch points,
some with ``max_robots``. The planner must give the oracle's key (robots, cost, completion, in the
objective's order) with a composition the oracle finds optimal, prove it (status "optimal" or
"infeasible"), and every plan must replay: each robot with its own kind's energy from a launch
point, within the limits.
"""

from __future__ import annotations

import random
from fractions import Fraction
from typing import Any

import pytest

from app.planner import PlannerLimits, parse_scenario, plan_mission
from app.planner.types.plan import Plan
from tests.planner.budgets import proving
from tests.planner.invariants import assert_most_cells, check_plan
from tests.planner.oracle_fleet import most_cells_any_subfleet, solve_fleet
from tests.planner.test_oracle_fleet import at, scenario, tiny

SEEDS = range(60)


def random_mixed(seed: int) -> dict[str, Any]:
    rng = random.Random(7_000 + seed)
    cols, rows, n = rng.choice([(3, 3, 4), (4, 2, 5), (4, 1, 5), (3, 2, 4), (2, 2, 3), (5, 1, 4)])
    cells = [(c, r) for r in range(rows) for c in range(cols)]
    blocked_pool = list(cells)
    rng.shuffle(blocked_pool)
    kinds: list[dict[str, Any]] = []
    for i in range(2):
        profile: str | dict[str, Any]
        if rng.random() < 0.2:
            profile = "wheeled" if i == 0 else dict(tiny(10_000.0, "big"))
        else:
            profile = tiny(float(rng.choice([80, 100, 140, 160, 200, 260, 1000])), f"k{i}")
        kinds.append(
            {
                "profile": profile,
                "available": rng.randint(1, 2),
                "cost": rng.choice([1, 2, 0.5, 3]),
            }
        )
    data = scenario(
        cols * 10,
        rows * 10,
        n * 10,
        rng.choice([0.5, 0.7, 0.9, 1.0]),
        {"mix": kinds, "objective": rng.choice(["robots", "cost"])},
        connectivity=rng.choice([4, 8]),
    )
    points = rng.sample(cells, rng.choice([1, 1, 2, 2, 3]))
    if len(points) == 1 and rng.random() < 0.5:
        data["start"] = at(*points[0])
    else:
        data["launch_points"] = [
            {"name": f"p{i}", **at(*cell), **({"max_robots": 1} if rng.random() < 0.6 else {})}
            for i, cell in enumerate(points)
        ]
    data["blocked_cells"] = [list(c) for c in blocked_pool if c not in points and rng.random() < 0.15]
    return data


def _key(plan: Plan, objective: str) -> tuple[Fraction, Fraction, int] | None:
    if not plan.feasible or plan.completion_epochs is None or plan.total_cost is None:
        return None
    robots = Fraction(plan.fleet_size or 0)
    cost = Fraction(repr(plan.total_cost))
    if objective == "cost":
        return (cost, robots, plan.completion_epochs)
    return (robots, cost, plan.completion_epochs)


def _check_robots(plan: Plan, data: dict[str, Any]) -> None:
    """Each robot's profile is an entry's, it starts at a launch point (or the start), within
    every max_robots, and the composition counts the robots."""
    names = [p.name for p in plan.profiles]
    assert [r.profile for r in plan.robots] == sorted((r.profile for r in plan.robots), key=names.index)
    assert plan.composition is not None or not plan.robots
    if plan.composition is not None:
        counts = {c.profile: c.count for c in plan.composition}
        assert sum(counts.values()) == len(plan.robots)
        for name, count in counts.items():
            assert sum(1 for r in plan.robots if r.profile == name) == count
    if "launch_points" in data:
        assert plan.launch_points is not None
        for point, spec in zip(plan.launch_points, data["launch_points"], strict=True):
            starting = [r for r in plan.robots if (r.path[0].col, r.path[0].row) == (point.col, point.row)]
            assert point.robots == len(starting)
            assert all(r.launch_point == point.name for r in starting)
            if "max_robots" in spec:
                assert len(starting) <= spec["max_robots"]
        launch_cells = {(p.col, p.row) for p in plan.launch_points}
        assert all((r.path[0].col, r.path[0].row) in launch_cells for r in plan.robots)


STAGES = {
    "default": ({}, PlannerLimits()),
    # The state search off: the per-robot RP model (kinds, launch choice) decides every trial.
    "milp": ({}, PlannerLimits(exhaustive_max_states=0)),
    "paper": ({"formulation": "paper"}, PlannerLimits()),
}


@pytest.mark.parametrize("stage", list(STAGES))
@pytest.mark.parametrize("seed", SEEDS)
def test_mixed_fleets_and_launch_points_match_the_oracle(seed: int, stage: str) -> None:
    data = random_mixed(seed)
    oracle = solve_fleet(data)
    solver, limits = STAGES[stage]
    run = proving(data)
    run["solver"].update(solver)
    plan = plan_mission(parse_scenario(run), limits=limits)
    where = f"seed {seed}: {plan.message}"
    assert (plan.grid.free_cells, plan.grid.required_cells, plan.grid.instants) == (
        oracle.free_cells,
        oracle.required_cells,
        oracle.instants,
    ), where
    _check_robots(plan, data)
    check_plan(plan, data)
    if oracle.key is None:
        assert plan.status == "infeasible", where
        assert_most_cells(plan, most_cells_any_subfleet(data), where)
        return
    assert plan.status == "optimal", where
    assert _key(plan, data["fleet"]["objective"]) == oracle.key, where
    assert plan.composition is not None
    assert tuple(c.count for c in plan.composition) in oracle.compositions, where


def test_the_generator_covers_the_cases() -> None:
    """The seeds hold both objectives, launch limits, infeasible and feasible answers."""
    docs = [random_mixed(seed) for seed in SEEDS]
    assert {d["fleet"]["objective"] for d in docs} == {"robots", "cost"}
    assert any("start" in d for d in docs) and any(len(d.get("launch_points", [])) >= 2 for d in docs)
    assert any("max_robots" in p for d in docs for p in d.get("launch_points", []))
    keys = [solve_fleet(d).key for d in docs[:20]]
    assert any(k is None for k in keys) and any(k is not None for k in keys)
