"""The simulated fleet (``sarplan simulate``): on its plan without faults its reports are the
plan's own positions and charges, so tracking them shows no robot behind and no alert; each fault
does what it says; the same seed gives the same noisy reports."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import pytest

from app.planner import parse_scenario, plan_mission
from app.planner.execution.alerts import state_alerts
from app.planner.execution.field import capacities_j, field_grid, followed
from app.planner.execution.ingest import FieldContext, normalise
from app.planner.execution.rules import ExecutionRules
from app.planner.execution.simulate import Faults, SimulatedFleet
from app.planner.execution.track import execution_now
from app.planner.types.execution import parse_reports
from tests.planner.conftest import load_example


@pytest.fixture(scope="module")
def planned() -> Any:
    scenario = parse_scenario(load_example("georeferenced-obstacles"))
    plan = plan_mission(scenario)
    grid = field_grid(scenario)
    return plan, grid, followed(plan, scenario, grid)


def test_without_faults_the_reports_are_the_plan(planned: Any) -> None:
    plan, grid, follow = planned
    caps = capacities_j([plan])
    fleet = SimulatedFleet(plan, caps, Faults())
    robot = plan.robots[0]
    for k, point in enumerate(robot.path):
        report = next(r for r in fleet.reports_at(point.time_s, k) if r["robot_id"] == robot.robot_id)
        assert (report["x_m"], report["y_m"]) == (pytest.approx(point.x_m), pytest.approx(point.y_m))
        assert report["battery"]["charge_j"] == pytest.approx(robot.battery_j[k], abs=1e-3)
    # Midway between two instants: halfway between the cell centres.
    a, b = robot.path[1], robot.path[2]
    mid = next(r for r in fleet.reports_at((a.time_s + b.time_s) / 2, 99) if r["robot_id"] == robot.robot_id)
    assert mid["x_m"] == pytest.approx((a.x_m + b.x_m) / 2)
    # Tracked: nobody behind, no alert.
    t = plan.robots[0].path[3].time_s
    context = FieldContext(grid, caps, datetime(2026, 1, 1, tzinfo=UTC), 1.0, t + 1, ExecutionRules())
    tracked = normalise(parse_reports({"reports": fleet.reports_at(t, 3)}), context)
    latest = {r.robot_id: r for r in tracked}
    first = [0.0] * plan.timeline[3].explored_cells
    now = execution_now(follow, list(latest), latest, first, t + 1)
    assert all(r.behind_epochs == 0 for r in now.robots)
    assert state_alerts(now, caps, ExecutionRules()) == []


def test_each_fault(planned: Any) -> None:
    plan, _, _ = planned
    caps = capacities_j([plan])
    r1, r2 = (r.robot_id for r in plan.robots[:2])
    fleet = SimulatedFleet(plan, caps, Faults(lost_at_s={r1: 20.0}, silent_from_s={r2: 30.0}))
    at_10 = {r["robot_id"]: r for r in fleet.reports_at(10.0, 1)}
    assert set(at_10) == {r.robot_id for r in plan.robots}
    at_20 = {r["robot_id"]: r for r in fleet.reports_at(20.0, 2)}
    assert at_20[r1]["state"] == "lost" and at_20[r2]["state"] != "lost"
    at_30 = {r["robot_id"]: r for r in fleet.reports_at(30.0, 3)}
    assert r1 not in at_30 and r2 not in at_30
    drained = SimulatedFleet(plan, caps, Faults(drain_factor={r1: 1.3}))
    robot = plan.robots[0]
    k = next(i for i, p in enumerate(robot.path) if p.time_s == 30.0)
    used = caps[r1] - robot.battery_j[k]
    report = next(r for r in drained.reports_at(30.0, 3) if r["robot_id"] == r1)
    assert used > 0 and report["battery"]["charge_j"] == pytest.approx(caps[r1] - 1.3 * used, abs=1e-3)


def test_noise_is_seeded(planned: Any) -> None:
    plan, _, _ = planned
    caps = capacities_j([plan])
    noisy = Faults(position_noise_m=1.0, battery_noise=0.01)
    one = SimulatedFleet(plan, caps, noisy, seed=7).reports_at(10.0, 1)
    two = SimulatedFleet(plan, caps, noisy, seed=7).reports_at(10.0, 1)
    clean = SimulatedFleet(plan, caps, Faults()).reports_at(10.0, 1)
    assert one == two and one != clean
    assert all(0 <= r["battery"]["charge_j"] <= caps[r["robot_id"]] for r in one)
