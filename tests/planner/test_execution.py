"""Execution tracking (issue 21) on a planned example: reports checked against the plan and
tracked on its grid, each robot and the mission against the plan, the alerts, the field state a
replan starts from, and the trails. Known answers are worked out from the plan's own numbers."""

from __future__ import annotations

import csv
import io
import math
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest

from app.planner import InvalidScenarioError, Plan, parse_scenario, plan_mission, validate_replan
from app.planner.compile.grid import Grid
from app.planner.execution.alerts import report_alerts, robot_alerts, state_alerts
from app.planner.execution.field import capacities_j, field_grid, followed, replan_request
from app.planner.execution.ingest import FieldContext, TrackedReport, normalise
from app.planner.execution.rules import ExecutionRules
from app.planner.execution.track import Followed, behind_epochs, execution_now, instant_at
from app.planner.execution.trails import CSV_COLUMNS, trails_csv, trails_geojson
from app.planner.types.execution import parse_reports
from app.planner.types.scenario import Scenario
from tests.planner.conftest import load_example

T0 = datetime(2026, 5, 1, 8, 0, tzinfo=UTC)
RULES = ExecutionRules()


@pytest.fixture(scope="module")
def planned() -> tuple[Scenario, Plan, Grid, Followed]:
    scenario = parse_scenario(load_example("georeferenced-obstacles"))
    plan = plan_mission(scenario)
    assert plan.feasible and plan.robots
    grid = field_grid(scenario)
    return scenario, plan, grid, followed(plan, scenario, grid)


def _context(grid: Grid, plan: Plan, now_s: float = 60.0) -> FieldContext:
    return FieldContext(
        grid=grid, capacities_j=capacities_j([plan]), started_at=T0, time_scale=1.0, now_s=now_s, rules=RULES
    )


def _report(**fields: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "robot_id": 1,
        "seq": 1,
        "t_s": 10.0,
        "x_m": 5.0,
        "y_m": 5.0,
        "battery": {"percent": 90},
        "state": "exploring",
    }
    return {**base, **fields}


def _issues(exc: pytest.ExceptionInfo[InvalidScenarioError]) -> dict[str, str]:
    return {i.pointer: i.message for i in exc.value.issues}


def test_a_batch_names_every_bad_field_by_its_pointer() -> None:
    body = {
        "reports": [
            _report(),
            _report(battery={"charge_j": 1, "percent": 5}),
            _report(lon=2.17),
            _report(state="asleep", seq=-1),
        ]
    }
    with pytest.raises(InvalidScenarioError) as exc:
        parse_reports(body)
    issues = _issues(exc)
    assert "/reports/1/battery" in issues and "charge_j or as percent" in issues["/reports/1/battery"]
    assert "/reports/2" in issues and "x_m and y_m or as lon and lat" in issues["/reports/2"]
    assert set(issues) >= {"/reports/3/state", "/reports/3/seq"}
    assert not any(p.startswith("/reports/0") for p in issues)


def test_the_plan_rules_out_unknown_robots_far_positions_bad_times_and_overcharge(planned: Any) -> None:
    _, plan, grid, _ = planned
    capacity = capacities_j([plan])[1]
    known = len(plan.robots)
    batch = parse_reports(
        {
            "reports": [
                _report(),  # good
                _report(robot_id=known + 1),
                _report(x_m=-25.0),  # 25 m west of the area, tolerance 20 m
                _report(t_s=None, timestamp=(T0 - timedelta(seconds=6)).isoformat()),
                _report(t_s=66.0),  # now is 60 s, skew 5 s
                _report(battery={"charge_j": capacity * 1.01}),
                _report(explored_cells=[[6, 0]]),
            ]
        }
    )
    with pytest.raises(InvalidScenarioError) as exc:
        normalise(batch, _context(grid, plan))
    issues = _issues(exc)
    assert set(issues) == {
        "/reports/1/robot_id",
        "/reports/2/x_m",
        "/reports/3/timestamp",
        "/reports/4/t_s",
        "/reports/5/battery/charge_j",
        "/reports/6/explored_cells/0",
    }
    assert "25.0 m outside the area" in issues["/reports/2/x_m"]
    assert "before the deployment" in issues["/reports/3/timestamp"]
    assert "in the future" in issues["/reports/4/t_s"]


def test_small_errors_are_tolerated_and_an_obstacle_position_is_tracked_at_the_nearest_free_cell(
    planned: Any,
) -> None:
    _, plan, grid, _ = planned
    capacity = capacities_j([plan])[1]
    batch = parse_reports(
        {
            "reports": [
                _report(x_m=-3.0, y_m=5.0),  # 3 m outside
                _report(seq=2, t_s=None, timestamp=(T0 - timedelta(seconds=2)).isoformat()),
                _report(seq=3, x_m=22.0, y_m=5.0, battery={"percent": 50}),  # in the obstacle x 20-30, y 0-20
                _report(
                    seq=4, t_s=None, timestamp=(T0 + timedelta(seconds=30)).isoformat(), x_m=28.0, y_m=15.0
                ),
            ]
        }
    )
    out = normalise(batch, _context(grid, plan))
    assert [r.cell for r in out] == [(0, 0), (0, 0), (1, 0), (3, 1)]
    assert [r.on_obstacle for r in out] == [True, False, True, True]
    assert out[1].t_s == 0.0 and out[3].t_s == 30.0
    assert out[2].battery_j == pytest.approx(0.5 * capacity)


def test_lon_lat_positions_are_tracked_in_the_local_frame(planned: Any) -> None:
    _, plan, grid, _ = planned
    assert grid.frame is not None
    lon, lat = grid.frame.to_lonlat(35.0, 25.0)
    out = normalise(
        parse_reports({"reports": [_report(x_m=None, y_m=None, lon=lon, lat=lat)]}), _context(grid, plan)
    )
    assert out[0].cell == (3, 2)
    assert out[0].x_m == pytest.approx(35.0, abs=1e-6)


def _tracked(robot_id: int, t_s: float, cell: tuple[int, int], battery_j: float, **kw: Any) -> TrackedReport:
    x, y = (cell[0] + 0.5) * 10, (cell[1] + 0.5) * 10
    state, errors = kw.get("state", "exploring"), kw.get("errors", ())
    return TrackedReport(
        robot_id=robot_id, seq=int(t_s), t_s=t_s, x_m=x, y_m=y, cell=cell, on_obstacle=False,
        battery_j=battery_j, state=state, explored_cells=None, errors=errors,
    )  # fmt: skip


def test_a_robot_on_plan_is_not_behind_and_its_battery_matches(planned: Any) -> None:
    _, plan, _, follow = planned
    robot = plan.robots[0]
    k = min(3, len(robot.path) - 1)
    point = robot.path[k]
    report = _tracked(robot.robot_id, point.time_s, (point.col, point.row), robot.battery_j[k])
    now = execution_now(follow, [robot.robot_id], {robot.robot_id: report}, [], point.time_s + 4)
    me = now.robots[0]
    assert me.behind_epochs == 0
    assert me.battery_planned_j == pytest.approx(robot.battery_j[k])
    assert me.last_report_age_s == pytest.approx(4.0)
    # Measured drain = the plan's own over the first k epochs.
    elapsed = point.time_s - robot.path[0].time_s
    drain = (robot.battery_j[0] - robot.battery_j[k]) / elapsed
    assert me.drain_w == pytest.approx(drain)
    assert me.battery_at_path_end_j == pytest.approx(
        robot.battery_j[k] - drain * (robot.path[-1].time_s - point.time_s)
    )


def test_behind_counts_epochs_to_the_nearest_path_point() -> None:
    from app.planner.types.paths import PathPoint

    path = [PathPoint(instant=i + 1, time_s=10.0 * i, col=i, row=0, x_m=10 * i + 5, y_m=5) for i in range(6)]
    assert instant_at(path, 25.0) == 2 and instant_at(path, -1) == 0 and instant_at(path, 99) == 5
    assert behind_epochs(path, (1, 0), 40.0, 8) == 3  # planned at col 4, it is at col 1
    assert behind_epochs(path, (5, 1), 20.0, 4) == -3  # ahead: by col 5 when planned at col 2
    assert behind_epochs(path, (5, 1), 20.0, 8) == -2  # cols 4 and 5 one move away: the one nearer now
    assert behind_epochs(path, (2, 0), 20.0, 4) == 0


def test_projected_completion_follows_the_explored_curve(planned: Any) -> None:
    _, plan, _, follow = planned
    timeline = plan.timeline
    assert plan.completion_s is not None
    # Explored as planned at instant 3, reported at the time of instant 5: two epochs late.
    at3 = timeline[3]
    first = [0.0] * at3.explored_cells
    now = execution_now(follow, [], {}, first, timeline[5].time_s)
    reached = next(p for p in timeline if p.explored_cells >= at3.explored_cells)
    assert now.projected_completion_s == pytest.approx(
        plan.completion_s + timeline[5].time_s - reached.time_s
    )
    assert now.target_met_s is None
    k = plan.grid.required_cells
    met = execution_now(follow, [], {}, [float(i) for i in range(k + 2)], 500.0)
    assert met.target_met_s == float(k - 1) and met.projected_completion_s == float(k - 1)


def test_alerts_each_rule(planned: Any) -> None:
    _, plan, _, follow = planned
    caps = capacities_j([plan])
    robots = plan.robots
    r1 = robots[0]
    k = min(4, len(r1.path) - 1)
    p = r1.path[k]
    low = r1.battery_j[k] - 0.2 * caps[r1.robot_id]  # 20 % below: battery_low, and drains too fast
    latest = {r1.robot_id: _tracked(r1.robot_id, p.time_s, (r1.path[0].col, r1.path[0].row), max(low, 1.0))}
    now = execution_now(follow, [r.robot_id for r in robots], latest, [], p.time_s + 31)
    kinds = {(a.kind, a.robot_id) for a in state_alerts(now, caps, RULES)}
    assert ("battery_low", r1.robot_id) in kinds
    assert ("silent", r1.robot_id) in kinds  # 31 s since its report
    for other in robots[1:]:
        assert ("silent", other.robot_id) in kinds  # never reported, 30 s since t0 passed
    behind = now.robots[0].behind_epochs
    assert behind == k
    assert (("behind", r1.robot_id) in kinds) == (k > RULES.behind_epochs)
    assert ("completion_late", None) in kinds  # nothing explored at all by then
    # Lost and fatal come from the reports themselves.
    lost = _tracked(2, 5.0, (0, 0), 100.0, state="lost")
    fatal = _tracked(
        3, 7.0, (0, 0), 100.0, errors=({"level": "fatal", "type": "motor", "description": None},)
    )
    assert {(a.kind, a.robot_id) for a in report_alerts([lost, fatal])} == {("lost", 2), ("fatal_error", 3)}


def test_no_alert_on_plan(planned: Any) -> None:
    _, plan, _, follow = planned
    caps = capacities_j([plan])
    t = plan.robots[0].path[2].time_s
    latest = {
        r.robot_id: _tracked(r.robot_id, t, (r.path[2].col, r.path[2].row), r.battery_j[2])
        for r in plan.robots
    }
    first = [0.0] * plan.timeline[2].explored_cells
    now = execution_now(follow, list(latest), latest, first, t + 1)
    assert state_alerts(now, caps, RULES) == []


def test_a_replan_from_the_field_state(planned: Any) -> None:
    scenario, plan, grid, _ = planned
    caps = capacities_j([plan])
    r1, r2 = plan.robots[0], plan.robots[1]
    latest = {
        r1.robot_id: _tracked(r1.robot_id, 20.0, (r1.path[2].col, r1.path[2].row), r1.battery_j[2]),
        r2.robot_id: _tracked(
            r2.robot_id, 15.0, (r2.path[1].col, r2.path[1].row), r2.battery_j[1], state="lost"
        ),
    }
    request = replan_request(plan, grid, latest, [(0, 0), (1, 0)], caps, RULES)
    assert request.elapsed_s == 20.0
    by_id = {r.robot_id: r for r in request.robots}
    assert by_id[r2.robot_id].status == "lost"
    assert by_id[r1.robot_id].status == "active"
    assert (by_id[r1.robot_id].x_m, by_id[r1.robot_id].y_m) == grid.centre_m(
        grid.index[(r1.path[2].col, r1.path[2].row)]
    )
    for other in plan.robots[2:]:
        assert by_id[other.robot_id].status == "lost"  # never reported
    validate_replan(scenario, plan, request)  # the planner accepts it as any replan


def test_trails_as_geojson_and_csv(planned: Any) -> None:
    _, _, grid, _ = planned
    reports = [
        _tracked(1, 0.0, (0, 0), 100.0),
        _tracked(1, 10.0, (1, 1), 90.0),
        _tracked(2, 5.0, (0, 0), 80.0),
    ]
    doc = trails_geojson(reports, grid.frame, T0)
    one, two = doc["features"]
    assert one["geometry"]["type"] == "LineString" and two["geometry"]["type"] == "Point"
    assert one["properties"]["times_s"] == [0.0, 10.0]
    assert one["properties"]["datetimes"][1] == "2026-05-01T08:00:10Z"
    lon, lat = one["geometry"]["coordinates"][1]
    x, y = grid.frame.to_local(lon, lat)  # type: ignore[union-attr]
    assert math.hypot(x - 15, y - 15) < 0.01
    rows = list(csv.reader(io.StringIO(trails_csv(reports, grid.frame, T0))))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 4
    with pytest.raises(Exception, match="not georeferenced"):
        trails_geojson(reports, None, T0)


def test_a_robot_more_epochs_behind_than_the_limit_raises_behind(planned: Any) -> None:
    _, plan, _, follow = planned
    caps = capacities_j([plan])
    robot = plan.robots[0]
    k = 3
    start = robot.path[0]
    # Still at its launch cell when the plan has it k epochs on, with the plan's charge then.
    latest = {
        robot.robot_id: _tracked(
            robot.robot_id, robot.path[k].time_s, (start.col, start.row), robot.battery_j[k]
        )
    }
    now = execution_now(follow, [robot.robot_id], latest, [], robot.path[k].time_s)
    assert now.robots[0].behind_epochs == k
    strict = ExecutionRules(behind_epochs=k - 1)
    assert ("behind", robot.robot_id) in {
        (a.kind, a.robot_id) for a in robot_alerts(now.robots, caps, strict)
    }
    lenient = ExecutionRules(behind_epochs=k)
    assert ("behind", robot.robot_id) not in {
        (a.kind, a.robot_id) for a in robot_alerts(now.robots, caps, lenient)
    }
