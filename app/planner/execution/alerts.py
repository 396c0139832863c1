"""The alerts an execution raises, from its state now and the reports of a batch.

Each alert has a kind and a subject (a robot, or the mission) and is raised once per
execution (the service stores it under that key); it carries the time it became true, in
seconds since t0. The rules (thresholds in :class:`ExecutionRules`):

- ``silent``: no report from a robot for more than ``silent_after_s`` (since its last report;
  since t0 for one that never reported); raised at that time;
- ``lost``: a report with state "lost"; ``fatal_error``: a report with an error of level "fatal";
- ``battery_low``: the reported charge is below the plan's prediction at its time by more than
  ``battery_margin`` of the capacity; ``battery_dry``: at the measured drain it runs out
  before the path's last instant;
- ``behind``: more than ``behind_epochs`` epochs behind its path;
- ``completion_late``: the projected completion is after TRT.

Lost, fatal, dry and late mean the plan no longer holds (``PLAN_BREAKING``): the execution
suggests a replan.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from app.planner.execution.ingest import TrackedReport
from app.planner.execution.rules import ExecutionRules
from app.planner.types.execution import ExecutionNow, RobotNow

MISSION = "mission"
"""The subject of a mission-wide alert."""


@dataclass(frozen=True)
class Alert:
    kind: str
    subject: str
    """``robot:<id>`` or :data:`MISSION`."""
    robot_id: int | None
    t_s: float
    reason: str


def subject_of(robot_id: int) -> str:
    return f"robot:{robot_id}"


def report_alerts(reports: Iterable[TrackedReport]) -> list[Alert]:
    """The lost and fatal-error alerts of a batch, each robot's earliest."""
    found: dict[tuple[str, int], Alert] = {}
    for r in sorted(reports, key=lambda r: r.t_s):
        if r.state == "lost":
            found.setdefault(
                ("lost", r.robot_id),
                Alert(
                    "lost",
                    subject_of(r.robot_id),
                    r.robot_id,
                    r.t_s,
                    f"robot {r.robot_id} reported lost at {r.t_s:.1f} s",
                ),
            )
        if r.fatal:
            text = next(
                (e.get("description") or e.get("type") for e in r.errors if e.get("level") == "fatal"), None
            )
            reason = f"robot {r.robot_id} reported a fatal error at {r.t_s:.1f} s" + (
                f": {text}" if text else ""
            )
            found.setdefault(
                ("fatal_error", r.robot_id),
                Alert("fatal_error", subject_of(r.robot_id), r.robot_id, r.t_s, reason),
            )
    return list(found.values())


def state_alerts(now: ExecutionNow, capacities_j: Mapping[int, float], rules: ExecutionRules) -> list[Alert]:
    """The alerts that the execution's state now shows: each robot's silence and its report's
    (:func:`robot_alerts`), and the mission's late completion."""
    alerts: list[Alert] = []
    for robot in now.robots:
        if robot.state == "lost":
            continue
        rid = robot.robot_id
        since = robot.last_report_t_s if robot.last_report_t_s is not None else 0.0
        if now.now_s - since > rules.silent_after_s:
            heard = f"since its report at {since:.1f} s" if robot.last_report_t_s is not None else "since t0"
            reason = f"robot {rid} has sent nothing for {now.now_s - since:.0f} s ({heard})"
            alerts.append(Alert("silent", subject_of(rid), rid, since + rules.silent_after_s, reason))
    alerts += robot_alerts(now.robots, capacities_j, rules)
    late = now.projected_completion_s
    if late is not None and late > now.target_response_time_s + 1e-9:
        trt = now.target_response_time_s
        reason = f"the projected completion {late:.0f} s is after TRT {trt:.0f} s"
        alerts.append(Alert("completion_late", MISSION, None, now.now_s, reason))
    return alerts


def robot_alerts(
    robots: Iterable[RobotNow], capacities_j: Mapping[int, float], rules: ExecutionRules
) -> list[Alert]:
    """The battery and behind alerts that each robot's last report shows (at its time)."""
    alerts: list[Alert] = []
    for robot in robots:
        rid, t = robot.robot_id, robot.last_report_t_s
        if robot.state == "lost" or t is None or robot.battery_j is None:
            continue

        def add(kind: str, reason: str, rid: int = rid, t: float = t) -> None:
            alerts.append(Alert(kind, subject_of(rid), rid, t, reason))

        capacity = capacities_j.get(rid)
        if robot.battery_planned_j is not None and capacity:
            deficit = robot.battery_planned_j - robot.battery_j
            if deficit > rules.battery_margin * capacity:
                add(
                    "battery_low",
                    f"robot {rid}'s battery {robot.battery_j:.0f} J is {deficit:.0f} J below the plan's "
                    f"{robot.battery_planned_j:.0f} J (margin {rules.battery_margin:.0%} of {capacity:.0f})",
                )
        end = robot.battery_at_path_end_j
        if end is not None and end < 0 and robot.drain_w:
            dry_s = t + robot.battery_j / robot.drain_w
            add(
                "battery_dry",
                f"robot {rid} drains {robot.drain_w:.2f} W: its battery runs out at about {dry_s:.0f} s, "
                f"before its path ends at {robot.path_end_s:.0f} s",
            )
        if robot.behind_epochs is not None and robot.behind_epochs > rules.behind_epochs:
            limit = rules.behind_epochs
            add("behind", f"robot {rid} is {robot.behind_epochs} epochs behind its path (limit {limit})")
    return alerts
