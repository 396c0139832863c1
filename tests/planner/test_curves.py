"""Coverage curves (issue 11): the most cells a fleet of a given size explores by each instant,
against the exhaustive oracle on tiny grids.

For each random single-profile scenario (the fleet differential's generator, its first entry
only) and fleet size k = 1..3, the oracle's most cells by instant t (any joint plan battery
feasible to t_N, ``JointSearch.reaches_by``) must lie between the curve's explored cells and its
proven bound at every instant, and equal the explored cells where the curve says it is proven.
The plan the curve shows is checked too: its robots, paths and batteries replay."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from app.planner import InvalidScenarioError, coverage_curve, parse_scenario, plan_with_curves
from app.planner.fleet.curves import no_fewer_with_more
from app.planner.types.curve import CoverageCurve, CurvePoint
from app.planner.types.paths import RobotPlan
from tests.planner.budgets import proving
from tests.planner.oracle_fleet import JointSearch, fleet_problem, read_fleet_scenario
from tests.planner.test_fleet_differential import random_mixed

SEEDS = range(30)


def single(seed: int, robots: int) -> dict[str, Any]:
    data = random_mixed(seed)
    entry = data["fleet"]["mix"][0]
    data["fleet"] = {"profile": entry["profile"], "available": robots}
    if "launch_points" in data:
        for point in data["launch_points"]:
            point.pop("max_robots", None)  # a curve sends all k robots: no launch limit here
    return data


def oracle_by_instant(data: dict[str, Any]) -> list[int]:
    """The most cells by each instant (1-based), robots alive to t_N."""
    setup = read_fleet_scenario(data)
    search = JointSearch(fleet_problem(setup, (data["fleet"]["available"],)))
    free = len(setup.grid.free)
    most = []
    for deadline in range(1, setup.instants + 1):
        best = next((t for t in range(free, 0, -1) if search.reaches_by(t, deadline)), 0)
        most.append(best)
    return most


def _check_curve(curve: CoverageCurve, most: list[int], where: str) -> None:
    assert [p.instant for p in curve.points] == list(range(1, len(most) + 1)), where
    for p, m in zip(curve.points, most, strict=True):
        assert p.explored_cells <= m <= p.upper_bound_cells, (where, p, m)
        if p.explored_cells == p.upper_bound_cells:
            assert p.explored_cells == m, (where, p)
    counts = [p.explored_cells for p in curve.points]
    assert counts == sorted(counts), where
    assert curve.proven == all(p.explored_cells == p.upper_bound_cells for p in curve.points)


@pytest.mark.parametrize("robots", [1, 2, 3])
@pytest.mark.parametrize("seed", SEEDS)
def test_curves_match_the_oracle(seed: int, robots: int) -> None:
    data = single(seed, robots)
    curve = coverage_curve(parse_scenario(proving(data)), robots)
    where = f"seed {seed}, {robots} robot(s): {curve.message}"
    _check_curve(curve, oracle_by_instant(data), where)
    assert curve.fleet_size == robots and len(curve.robots) <= robots
    # The final count is the coverage stage's exact answer on these tiny grids.
    assert curve.points[-1].explored_cells == curve.points[-1].upper_bound_cells, where
    for robot in curve.robots:
        assert len(robot.path) == len(curve.points) == len(robot.battery_j)
        assert min(robot.battery_j) >= -1e-6, where


def test_a_curve_ignores_err_and_the_fleet_size_available() -> None:
    data = single(3, 1)
    low = copy.deepcopy(data)
    low["exploration_rate"] = 0.1
    a = coverage_curve(parse_scenario(proving(data)), 2)
    b = coverage_curve(parse_scenario(proving(low)), 2)
    assert a.points == b.points


def test_a_mixed_fleet_has_no_curve() -> None:
    with pytest.raises(InvalidScenarioError) as caught:
        coverage_curve(parse_scenario(random_mixed(0)), 2)
    assert caught.value.issues[0].loc == ("fleet",)


def test_a_study_point_carries_its_curves() -> None:
    data = single(5, 2)
    plan = plan_with_curves(parse_scenario(proving(data)), [1, 3])
    assert plan.curves is not None
    assert [c.fleet_size for c in plan.curves] == [1, 3]
    assert plan.curves[0].points == coverage_curve(parse_scenario(proving(data)), 1).points


def test_more_robots_explore_no_fewer_cells_at_any_instant() -> None:
    """A study point's curves never fall from one fleet size to a larger one, and still lie under
    their bounds (each raised count is a plan of the smaller fleet)."""
    for seed in SEEDS:
        data = single(seed, 3)
        sizes = [3, 1, 2]
        plan = plan_with_curves(parse_scenario(proving(data)), sizes)
        assert plan.curves is not None
        by_size = {c.fleet_size: c for c in plan.curves}
        assert [c.fleet_size for c in plan.curves] == sizes
        for k in (1, 2):
            small, large = by_size[k], by_size[k + 1]
            if len(large.robots) >= len(small.robots):
                for p, q in zip(small.points, large.points, strict=True):
                    assert q.explored_cells >= p.explored_cells, seed
            for q in large.points:
                assert q.explored_cells <= q.upper_bound_cells


def _curve(size: int, cells: list[int], bounds: list[int], robots: int) -> CoverageCurve:
    free = 10
    points = [
        CurvePoint(
            instant=i + 1,
            time_s=10.0 * i,
            explored_cells=c,
            explored_fraction=c / free,
            upper_bound_cells=b,
            upper_bound_fraction=b / free,
        )
        for i, (c, b) in enumerate(zip(cells, bounds, strict=True))
    ]
    robot = RobotPlan(robot_id=1, path=[], battery_j=[], energy_used_j=0.0, cells_explored=0)
    proven = cells == bounds
    return CoverageCurve(
        fleet_size=size,
        profile="p",
        proven=proven,
        points=points,
        robots=[robot] * robots,
        message="m",
        wall_time_s=0.0,
    )


def test_a_larger_fleet_is_raised_to_a_smaller_ones_counts() -> None:
    """Known answer: where 3 robots' plan found fewer cells than 2 robots' at an instant, the 2
    robots' count is shown (a plan of 3 with one staying put); a fleet that sends fewer robots
    than the smaller one is left as it is."""
    small = _curve(2, [1, 3, 5], [1, 3, 6], robots=2)
    large = _curve(3, [1, 2, 6], [1, 4, 7], robots=3)
    out = no_fewer_with_more([large, small])
    assert [p.explored_cells for p in out[0].points] == [1, 3, 6]
    assert [p.upper_bound_cells for p in out[0].points] == [1, 4, 7]
    assert out[1] == small
    assert not out[0].proven and "plan of 2 robot(s)" in out[0].message
    fewer_sent = _curve(3, [1, 2, 6], [1, 4, 7], robots=1)
    assert no_fewer_with_more([small, fewer_sent])[1] == fewer_sent
