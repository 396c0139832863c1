"""The execution now: each robot's last report against where its plan has it, and the
mission's explored share against the plan's curve.

Times are seconds since the deployment t0; the plan's instants are at ``PathPoint.time_s`` (a
replan's start at its ``elapsed_s``), one epoch apart. At a time t the plan is at the last
instant at or before t (the first before the path starts, the last after it ends).

- **Behind, in epochs**: at the robot's last report, the planned instant of that time less the
  instant of the path point nearest the reported cell (grid moves: Chebyshev distance on an
  8-connected grid, Manhattan on a 4-connected one; ties go to the instant nearer the planned
  one, then to the later). Measured at
  the last report, so a silent robot does not seem to fall behind (its silence is its own alert).
- **Battery**: the plan's battery (eq. 8, joules) at the last report's time against the
  reported charge; the measured drain is the plan's charge at the path's first instant less
  the reported charge, over the time between them, and the charge at the path's end is the
  reported charge less that drain to the path's last instant.
- **Explored**: the free cells the reports were in or listed, each at its first report's time.
  The target is met at the time of the K-th cell. Until then the projected completion is the
  plan's completion plus the delay of the explored count: now less the time of the plan's
  first instant that had explored as many cells.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

from app.planner.execution.ingest import TrackedReport
from app.planner.types.execution import ExecutionNow, RobotNow, TrackedPosition
from app.planner.types.paths import PathPoint, RobotPlan
from app.planner.types.plan import Plan


@dataclass(frozen=True)
class Followed:
    """The plan an execution compares against, with the grid facts it needs."""

    plan: Plan
    connectivity: int
    free_cells: int

    @cached_property
    def robots(self) -> dict[int, RobotPlan]:
        return {r.robot_id: r for r in self.plan.robots}


def instant_at(path: Sequence[PathPoint], t_s: float) -> int:
    """Index in ``path`` of the last point at or before ``t_s`` (0 before it starts)."""
    return max(0, bisect.bisect_right(path, t_s + 1e-9, key=lambda p: p.time_s) - 1)


def behind_epochs(path: Sequence[PathPoint], cell: tuple[int, int], t_s: float, connectivity: int) -> int:
    """Epochs the robot in ``cell`` at ``t_s`` is behind ``path`` (negative: ahead); see the module."""
    now = instant_at(path, t_s)
    col, row = cell

    def moves(p: PathPoint) -> int:
        dc, dr = abs(p.col - col), abs(p.row - row)
        return max(dc, dr) if connectivity == 8 else dc + dr

    best = min(range(len(path)), key=lambda k: (moves(path[k]), abs(k - now), -k))
    return now - best


def _position(point: PathPoint) -> TrackedPosition:
    return TrackedPosition(col=point.col, row=point.row, x_m=point.x_m, y_m=point.y_m)


def robot_now(
    robot_id: int, plan: RobotPlan | None, last: TrackedReport | None, now_s: float, connectivity: int
) -> RobotNow:
    planned = _position(plan.path[instant_at(plan.path, now_s)]) if plan is not None and plan.path else None
    if last is None:
        return RobotNow(
            robot_id=robot_id,
            state=None,
            last_seq=None,
            last_report_t_s=None,
            last_report_age_s=None,
            planned=planned,
            actual=None,
            behind_epochs=None,
            battery_j=None,
            battery_planned_j=None,
            drain_w=None,
            battery_at_path_end_j=None,
            path_end_s=plan.path[-1].time_s if plan is not None and plan.path else None,
        )
    actual = TrackedPosition(
        col=last.cell[0], row=last.cell[1], x_m=last.x_m, y_m=last.y_m, on_obstacle=last.on_obstacle
    )
    behind = planned_j = drain = at_end = end_s = None
    if plan is not None and plan.path:
        path = plan.path
        behind = behind_epochs(path, last.cell, last.t_s, connectivity)
        planned_j = plan.battery_j[instant_at(path, last.t_s)]
        end_s = path[-1].time_s
        elapsed = last.t_s - path[0].time_s
        if elapsed > 0:
            drain = max(0.0, (plan.battery_j[0] - last.battery_j) / elapsed)
            at_end = last.battery_j - drain * max(0.0, end_s - last.t_s)
    return RobotNow(
        robot_id=robot_id,
        state=last.state,
        last_seq=last.seq,
        last_report_t_s=last.t_s,
        last_report_age_s=max(0.0, now_s - last.t_s),
        planned=planned,
        actual=actual,
        behind_epochs=behind,
        battery_j=last.battery_j,
        battery_planned_j=planned_j,
        drain_w=drain,
        battery_at_path_end_j=at_end,
        path_end_s=end_s,
    )


def execution_now(
    followed: Followed,
    robot_ids: Sequence[int],
    latest: Mapping[int, TrackedReport],
    first_explored_s: Sequence[float],
    now_s: float,
) -> ExecutionNow:
    """The execution at ``now_s`` (seconds since t0). ``robot_ids``: every robot the execution
    knows; ``latest``: each one's last report (by time); ``first_explored_s``: the first report
    time of each explored free cell, ascending."""
    plan = followed.plan
    planned = followed.robots
    robots = [robot_now(i, planned.get(i), latest.get(i), now_s, followed.connectivity) for i in robot_ids]
    explored = len(first_explored_s)
    k = plan.grid.required_cells
    target_met = first_explored_s[k - 1] if explored >= k else None
    timeline = plan.timeline
    at_now = max((p for p in timeline if p.time_s <= now_s + 1e-9), key=lambda p: p.time_s, default=None)
    planned_fraction = (
        at_now.explored_fraction
        if at_now is not None
        else (timeline[0].explored_fraction if timeline else 0.0)
    )
    projected: float | None = target_met
    if projected is None and plan.completion_s is not None and timeline:
        reached = next((p for p in timeline if p.explored_cells >= explored), None)
        delay = max(0.0, now_s - reached.time_s) if reached is not None else 0.0
        projected = plan.completion_s + delay
    return ExecutionNow(
        now_s=now_s,
        robots=robots,
        explored_cells=explored,
        explored_fraction=explored / followed.free_cells if followed.free_cells else 0.0,
        planned_explored_fraction=planned_fraction,
        required_cells=k,
        target_met_s=target_met,
        projected_completion_s=projected,
        target_response_time_s=plan.target_response_time_s,
    )
