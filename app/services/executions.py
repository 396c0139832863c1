"""Execution use cases (issue 21): start an execution of a succeeded plan, take robots'
reports, show the execution against its plan with its alerts, acknowledge them, adopt a replan,
end it. The comparison itself is the planner's (:mod:`app.planner.execution`); this module
loads, stores and commits.

Reports are stored all or none: a batch the plan rules out in any report is refused whole with
every bad field named, and nothing of it is stored. A report already stored (same robot and
seq) is a duplicate and is not stored again; the same (robot, seq) with other content is refused.
"""

from __future__ import annotations

import threading
import uuid
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError
from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from app.config import Settings
from app.db import executions as db
from app.db import repository as repo
from app.db.engine import read_scope, session_scope
from app.db.models import (
    Execution,
    ExecutionAlert,
    ExecutionReport,
    ExecutionStatus,
    Mission,
    MissionStatus,
    utcnow,
)
from app.planner import FieldIssue, InvalidScenarioError, Plan, ReplanRequest, parse_scenario
from app.planner.execution import alerts as alert_rules
from app.planner.execution.field import capacities_j, field_grid, followed, replan_request
from app.planner.execution.ingest import FieldContext, TrackedReport, normalise
from app.planner.execution.rules import ExecutionRules
from app.planner.execution.track import Followed, execution_now, robot_now
from app.planner.types.execution import PLAN_BREAKING, ExecutionNow, parse_reports
from app.planner.types.issues import field_issues
from app.services import missions
from app.services.errors import ConflictError, NotFoundError
from app.services.queue import Dispatcher


class _Request(BaseModel):
    """A request body of executions: unknown fields refused, read-only once read."""

    model_config = ConfigDict(extra="forbid", frozen=True)


CONTEXT_CACHE_SIZE = 32
"""Executions whose grid and plan are kept in memory per process (a plan never changes)."""


def rules_of(settings: Settings) -> ExecutionRules:
    return ExecutionRules(
        position_tolerance_m=settings.execution_position_tolerance_m,
        clock_skew_s=settings.execution_clock_skew_s,
        silent_after_s=settings.execution_silent_after_s,
        battery_margin=settings.execution_battery_margin,
        behind_epochs=settings.execution_behind_epochs,
    )


class StartRequest(_Request):
    """``POST /missions/{id}/executions``."""

    started_at: datetime | None = Field(
        default=None, description="Deployment time t0 (RFC 3339 with offset); default: now."
    )
    time_scale: float = Field(
        default=1.0,
        strict=True,
        ge=1,
        le=1000,
        description=(
            "Execution seconds per wall-clock second: 1 in the field; more for an accelerated "
            "exercise (sarplan simulate), whose reports are then timed in execution seconds (t_s)."
        ),
    )


class AdoptRequest(_Request):
    """``POST /executions/{id}/adopt``."""

    mission_id: str = Field(
        max_length=36, description="A succeeded replan of the plan the execution follows."
    )


def _parse(model: type[BaseModel], body: object) -> Any:
    try:
        return model.model_validate({} if body is None else body)
    except ValidationError as exc:
        raise InvalidScenarioError(field_issues(exc)) from None


# --- loading ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Context:
    """What reports of one execution are checked and tracked against, for the plan it follows."""

    grid: Any
    followed: Followed
    capacities_j: dict[int, float]


_cache: OrderedDict[tuple[str, str], _Context] = OrderedDict()
_cache_lock = threading.Lock()


def _load_execution(
    session: Session, tenant: str, execution_id: str, *, for_update: bool = False
) -> Execution:
    execution = db.get_execution(session, tenant, execution_id, for_update=for_update)
    if execution is None:
        raise NotFoundError(f"no execution with id {execution_id!r}")
    return execution


def _plan_of(session: Session, mission_id: str) -> Plan:
    row = repo.get_plan(session, mission_id)
    if row is None:
        raise ConflictError(f"mission {mission_id} has no plan")
    return Plan.model_validate(row.document)


def _context(session: Session, execution: Execution, settings: Settings) -> _Context:
    key = (execution.id, execution.plan_mission_id)
    with _cache_lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    mission = repo.get_mission(session, execution.mission_id)
    assert mission is not None
    scenario = parse_scenario(mission.scenario, settings.planner_limits)
    grid = field_grid(scenario, settings.planner_limits)
    plan_ids = [execution.mission_id, *(a["mission_id"] for a in execution.adopted)]
    plans = {i: _plan_of(session, i) for i in dict.fromkeys(plan_ids)}
    if execution.plan_mission_id not in plans:
        plans[execution.plan_mission_id] = _plan_of(session, execution.plan_mission_id)
    context = _Context(
        grid=grid,
        followed=followed(plans[execution.plan_mission_id], scenario, grid),
        capacities_j=capacities_j(plans.values()),
    )
    with _cache_lock:
        _cache[key] = context
        while len(_cache) > CONTEXT_CACHE_SIZE:
            _cache.popitem(last=False)
    return context


def execution_seconds(execution: Execution, moment: datetime) -> float:
    """Seconds since t0 at the wall-clock ``moment``, on the execution's clock (its time_scale)."""
    return (moment - execution.started_at).total_seconds() * execution.time_scale


def tracked(row: ExecutionReport) -> TrackedReport:
    return TrackedReport(
        robot_id=row.robot_id,
        seq=row.seq,
        t_s=row.t_s,
        x_m=row.x_m,
        y_m=row.y_m,
        cell=(row.col, row.row),
        on_obstacle=row.on_obstacle,
        battery_j=row.battery_j,
        state=row.state,
        explored_cells=tuple((c, r) for c, r in row.explored_cells)
        if row.explored_cells is not None
        else None,
        errors=tuple(row.errors or ()),
    )


# --- start, end, adopt -------------------------------------------------------------------------


def start_execution(engine: Engine, tenant: str, mission_id: str, body: object) -> Execution:
    """Start executing the tenant's succeeded mission ``mission_id`` (one with robots) at t0;
    409 while it has an active execution."""
    request: StartRequest = _parse(StartRequest, body)
    now = utcnow()
    started_at = request.started_at or now
    if started_at.tzinfo is None:
        raise InvalidScenarioError.single(("started_at",), "a time without a UTC offset names no instant")
    if started_at > now:
        raise InvalidScenarioError.single(("started_at",), "the deployment time is in the future")
    with session_scope(engine) as session:
        mission = repo.get_tenant_mission(session, tenant, mission_id)
        if mission is None:
            raise NotFoundError(f"no mission with id {mission_id!r}")
        _require_plan_with_robots(session, mission)
        if db.active_execution(session, mission_id) is not None:
            raise ConflictError(
                f"mission {mission_id} has an active execution: end it before starting another"
            )
        execution = Execution(
            id=str(uuid.uuid4()),
            tenant=tenant,
            mission_id=mission_id,
            plan_mission_id=mission_id,
            status=ExecutionStatus.active.value,
            started_at=started_at.astimezone(UTC),
            time_scale=request.time_scale,
            created_at=now,
            adopted=[],
        )
        try:
            db.add_execution(session, execution)
        except IntegrityError:
            raise ConflictError(f"mission {mission_id} has an active execution") from None
        return execution


def _require_plan_with_robots(session: Session, mission: Mission) -> None:
    if mission.status != MissionStatus.succeeded.value:
        raise ConflictError(
            f"mission {mission.id} is {mission.status}: only a succeeded plan can be executed"
        )
    row = repo.get_plan_summary(session, mission.id)
    if row is None or not row.feasible or not row.fleet_size:
        raise ConflictError(f"mission {mission.id} has no feasible plan with robots to execute")


def end_execution(engine: Engine, tenant: str, execution_id: str) -> Execution:
    with session_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id, for_update=True)
        if execution.status == ExecutionStatus.active.value:
            execution.status = ExecutionStatus.ended.value
            execution.ended_at = utcnow()
            session.add(execution)
        return execution


def adopt_replan(engine: Engine, tenant: str, execution_id: str, body: object) -> Execution:
    """Follow the succeeded replan ``mission_id`` of the plan the execution follows now."""
    request: AdoptRequest = _parse(AdoptRequest, body)
    with session_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id, for_update=True)
        _require_active(execution)
        replan = repo.get_tenant_mission(session, tenant, request.mission_id)
        if replan is None:
            raise InvalidScenarioError.single(("mission_id",), f"no mission with id {request.mission_id!r}")
        if replan.parent_id != execution.plan_mission_id:
            raise InvalidScenarioError.single(
                ("mission_id",),
                f"mission {replan.id} is not a replan of mission {execution.plan_mission_id}, whose plan "
                "the execution follows",
            )
        try:
            _require_plan_with_robots(session, replan)
        except ConflictError as exc:
            raise InvalidScenarioError.single(("mission_id",), exc.detail) from None
        now = utcnow()
        execution.plan_mission_id = replan.id
        execution.adopted = [
            *execution.adopted,
            {
                "mission_id": replan.id,
                "adopted_at": now.isoformat(),
                "t_s": execution_seconds(execution, now),
            },
        ]
        session.add(execution)
        return execution


def _require_active(execution: Execution) -> None:
    if execution.status != ExecutionStatus.active.value:
        raise ConflictError(f"execution {execution.id} has ended")


# --- reports ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stored:
    stored: int
    duplicates: int
    alerts: list[ExecutionAlert]
    execution: Execution


def post_reports(engine: Engine, settings: Settings, tenant: str, execution_id: str, body: object) -> Stored:
    """Store a batch of reports (all or none) and raise the alerts they show."""
    batch = parse_reports(body)
    try:
        return _store(engine, settings, tenant, execution_id, batch)
    except IntegrityError:
        # Another request stored one of these (robot, seq) at the same time: they are
        # duplicates now, which the second pass sees.
        return _store(engine, settings, tenant, execution_id, batch)


def _store(engine: Engine, settings: Settings, tenant: str, execution_id: str, batch: Any) -> Stored:
    rules = rules_of(settings)
    with session_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id, for_update=True)
        _require_active(execution)
        context = _context(session, execution, settings)
        now = utcnow()
        field = FieldContext(
            grid=context.grid,
            capacities_j=context.capacities_j,
            started_at=execution.started_at,
            time_scale=execution.time_scale,
            now_s=execution_seconds(execution, now),
            rules=rules,
        )
        reports = normalise(batch, field)
        stored = db.stored_reports(session, execution.id, ((r.robot_id, r.seq) for r in reports))
        fresh: dict[tuple[int, int], TrackedReport] = {}
        issues: list[FieldIssue] = []
        for i, report in enumerate(reports):
            key = (report.robot_id, report.seq)
            earlier = tracked(stored[key]) if key in stored else fresh.get(key)
            if earlier is None:
                fresh[key] = report
            elif earlier != report:
                issues.append(
                    FieldIssue(
                        ("reports", i, "seq"),
                        f"robot {report.robot_id}'s report {report.seq} came before with other content",
                    )
                )
        if issues:
            raise InvalidScenarioError(issues)
        if execution.report_count + len(fresh) > settings.execution_max_reports:
            raise ConflictError(
                f"execution {execution.id} holds {execution.report_count} reports and may hold "
                f"{settings.execution_max_reports} (SARPLAN_EXECUTION_MAX_REPORTS): none of these were stored"
            )
        rows = {key: _row(execution.id, r, now) for key, r in fresh.items()}
        db.add_reports(session, list(rows.values()))
        newest: dict[int, TrackedReport] = {}
        for report in fresh.values():
            best = newest.get(report.robot_id)
            if best is None or (report.t_s, report.seq) > (best.t_s, best.seq):
                newest[report.robot_id] = report
        db.advance_latest(session, execution.id, [rows[(r.robot_id, r.seq)] for r in newest.values()])
        cells: dict[tuple[int, int], float] = {}
        for report in fresh.values():
            for cell in report.free_cells(context.grid):
                cells[cell] = min(cells.get(cell, report.t_s), report.t_s)
        db.add_cells(session, execution.id, cells)
        db.count_reports(session, execution, len(rows), now=now)
        # Each robot's newest report of the batch shows its battery and lag at that report's
        # time (true then, even when a later report came first).
        raised = alert_rules.report_alerts(fresh.values())
        raised += _robot_alerts(context, [newest[r] for r in sorted(newest)], field.now_s, rules)
        new = _raise(session, execution.id, raised, now)
        return Stored(stored=len(rows), duplicates=len(reports) - len(rows), alerts=new, execution=execution)


def _raise(
    session: Session, execution_id: str, alerts: Sequence[alert_rules.Alert], now: datetime
) -> list[ExecutionAlert]:
    """Raise ``alerts`` (those not raised before) and return the ones raised now."""
    if not alerts:
        return []
    before = {(a.kind, a.subject) for a in db.list_alerts(session, execution_id)}
    fresh = [a for a in alerts if (a.kind, a.subject) not in before]
    if not fresh:
        return []
    db.raise_alerts(session, execution_id, [_alert_values(a) for a in fresh], now=now)
    return [a for a in db.list_alerts(session, execution_id) if (a.kind, a.subject) not in before]


def _robot_alerts(
    context: _Context, latest: Sequence[TrackedReport], now_s: float, rules: ExecutionRules
) -> list[alert_rules.Alert]:
    """The battery and behind alerts of each robot's newest report in this batch."""
    planned = context.followed.robots
    robots = [
        robot_now(r.robot_id, planned.get(r.robot_id), r, now_s, context.followed.connectivity)
        for r in latest
    ]
    return alert_rules.robot_alerts(robots, context.capacities_j, rules)


def _alert_values(alert: alert_rules.Alert) -> dict[str, Any]:
    return {
        "kind": alert.kind,
        "subject": alert.subject,
        "robot_id": alert.robot_id,
        "t_s": alert.t_s,
        "reason": alert.reason[:500],
    }


def _row(execution_id: str, r: TrackedReport, now: datetime) -> ExecutionReport:
    return ExecutionReport(
        execution_id=execution_id,
        robot_id=r.robot_id,
        seq=r.seq,
        t_s=r.t_s,
        x_m=r.x_m,
        y_m=r.y_m,
        col=r.cell[0],
        row=r.cell[1],
        on_obstacle=r.on_obstacle,
        battery_j=r.battery_j,
        state=r.state,
        explored_cells=[list(c) for c in r.explored_cells] if r.explored_cells is not None else None,
        errors=list(r.errors) or None,
        received_at=now,
    )


def list_reports(
    engine: Engine,
    tenant: str,
    execution_id: str,
    *,
    robot: int | None,
    since_s: float | None,
    after: tuple[float, int] | None,
    limit: int,
) -> tuple[Execution, list[ExecutionReport]]:
    with read_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id)
        return execution, db.list_reports(
            session, execution.id, robot=robot, since_s=since_s, after=after, limit=limit
        )


# --- the execution now -------------------------------------------------------------------------


@dataclass(frozen=True)
class ExecutionView:
    execution: Execution
    now: ExecutionNow
    alerts: list[ExecutionAlert]
    replan_reasons: list[str]
    explored: list[tuple[int, int, float]] | None = None


def get_execution(engine: Engine, settings: Settings, tenant: str, execution_id: str) -> ExecutionView:
    """The execution now: each robot and the mission against the plan followed, and the alerts
    (those its state shows now are raised first). A read; it writes only when the state shows
    an alert not raised before (every poll and stream tick reads, and most raise nothing)."""
    rules = rules_of(settings)
    with read_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id)
        context = _context(session, execution, settings)
        now = utcnow()
        now_s = execution_seconds(execution, execution.ended_at or now)
        latest = {i: tracked(r) for i, r in db.latest_of(session, execution.id).items()}
        ids = sorted(set(context.followed.robots) | set(latest))
        view = execution_now(
            context.followed, ids, latest, db.first_explored_times(session, execution.id), now_s
        )
        alerts = db.list_alerts(session, execution.id)
    if execution.status == ExecutionStatus.active.value:
        raised = {(a.kind, a.subject) for a in alerts}
        found = [
            a
            for a in alert_rules.state_alerts(view, context.capacities_j, rules)
            if (a.robot_id is None or a.robot_id in context.followed.robots)
            and (a.kind, a.subject) not in raised
        ]
        if found:
            with session_scope(engine) as session:
                db.raise_alerts(session, execution.id, [_alert_values(a) for a in found], now=now)
                alerts = db.list_alerts(session, execution.id)
    reasons = [a.reason for a in alerts if a.kind in PLAN_BREAKING and a.t_s >= _adopted_at(execution)]
    return ExecutionView(execution=execution, now=view, alerts=alerts, replan_reasons=reasons)


def _adopted_at(execution: Execution) -> float:
    """When the plan followed was adopted (0: the mission's own), seconds since t0: alerts
    before it were answered by that replan."""
    return float(execution.adopted[-1]["t_s"]) if execution.adopted else 0.0


def list_executions(engine: Engine, tenant: str, mission_id: str) -> list[Execution]:
    with read_scope(engine) as session:
        if repo.get_tenant_mission(session, tenant, mission_id) is None:
            raise NotFoundError(f"no mission with id {mission_id!r}")
        return list(db.list_executions(session, tenant, mission_id))


def acknowledge(
    engine: Engine, tenant: str, execution_id: str, alert_id: int, by: str
) -> tuple[Execution, ExecutionAlert]:
    with session_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id)
        alert = db.get_alert(session, execution.id, alert_id)
        if alert is None:
            raise NotFoundError(f"no alert {alert_id} in execution {execution_id}")
        if alert.acknowledged_at is None:
            alert.acknowledged_at = utcnow()
            alert.acknowledged_by = by[:64]
            session.add(alert)
        return execution, alert


# --- replan from the field ---------------------------------------------------------------------


@dataclass(frozen=True)
class FieldReplan:
    parent_id: str
    """The plan the execution follows: the replan's parent."""
    request: ReplanRequest


class FromExecution(_Request):
    """``POST /missions/{id}/replans`` from an execution's latest reports."""

    from_execution: str = Field(
        max_length=36, description="The execution whose reports give the field state."
    )
    reinforcements: bool = Field(
        default=False,
        strict=True,
        description="Robots of the unused fleet may be sent from the launch points.",
    )


def is_field_replan(body: object) -> bool:
    return isinstance(body, dict) and "from_execution" in body


def accept_field_replan(
    engine: Engine,
    dispatcher: Dispatcher,
    settings: Settings,
    tenant: str,
    mission_id: str,
    body: object,
    *,
    idempotency_key: str | None,
) -> missions.Accepted:
    """A replan of the plan execution ``from_execution`` follows, from its field state now
    (:func:`field_replan`); then as any replan. The same Idempotency-Key and body give the
    first replan back, even after more reports came in."""
    request: FromExecution = _parse(FromExecution, body)
    built = field_replan(
        engine, settings, tenant, mission_id, request.from_execution, reinforcements=request.reinforcements
    )
    return missions.accept_replan(
        engine,
        dispatcher,
        settings,
        tenant,
        built.parent_id,
        built.request.model_dump(mode="json"),
        idempotency_key=idempotency_key,
        request_body={"from_execution": body},
    )


def field_replan(
    engine: Engine,
    settings: Settings,
    tenant: str,
    mission_id: str,
    execution_id: str,
    *,
    reinforcements: bool,
) -> FieldReplan:
    """The replanning request of the plan that execution ``execution_id`` of mission
    ``mission_id`` follows, from its robots' latest reports (:func:`replan_request`)."""
    with read_scope(engine) as session:
        execution = db.get_execution(session, tenant, execution_id)
        if execution is None:
            raise InvalidScenarioError.single(("from_execution",), f"no execution with id {execution_id!r}")
        if mission_id not in (execution.mission_id, execution.plan_mission_id):
            raise InvalidScenarioError.single(
                ("from_execution",),
                f"execution {execution_id} executes mission {execution.mission_id} (and follows the plan of "
                f"mission {execution.plan_mission_id}), not mission {mission_id}",
            )
        context = _context(session, execution, settings)
        latest = {i: tracked(r) for i, r in db.latest_of(session, execution.id).items()}
        explored = [(c, r) for c, r, _ in db.explored_cells(session, execution.id)]
        request = replan_request(
            context.followed.plan,
            context.grid,
            latest,
            explored,
            context.capacities_j,
            rules_of(settings),
            reinforcements=reinforcements,
        )
        return FieldReplan(parent_id=execution.plan_mission_id, request=request)


def explored_cells(engine: Engine, tenant: str, execution_id: str) -> list[tuple[int, int, float]]:
    with read_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id)
        return db.explored_cells(session, execution.id)


def get_row(engine: Engine, tenant: str, execution_id: str) -> Execution:
    with read_scope(engine) as session:
        return _load_execution(session, tenant, execution_id)


@dataclass(frozen=True)
class Trails:
    reports: list[TrackedReport]
    frame: Any
    started_at: datetime


def trails(engine: Engine, settings: Settings, tenant: str, execution_id: str) -> Trails:
    """Every report of the execution, for its trails."""
    with read_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id)
        context = _context(session, execution, settings)
        rows = db.all_reports(session, execution.id)
        return Trails([tracked(r) for r in rows], context.grid.frame, execution.started_at)


def reports_after(
    engine: Engine, tenant: str, execution_id: str, after_id: int, limit: int
) -> list[ExecutionReport]:
    """Reports stored after the one with id ``after_id``, in the order stored (an execution's
    batches are stored one at a time, under its row's lock, so ids grow in commit order)."""
    with read_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id)
        return db.reports_after(session, execution.id, after_id, limit)


class ConnectionReport(_Request):
    """``POST /executions/{id}/connection``: a robot's link went down (VDA 5050 ``connection``)."""

    robot_id: int = Field(ge=1, strict=True)
    connection_state: Literal["ONLINE", "OFFLINE", "CONNECTIONBROKEN"]
    t_s: float | None = Field(default=None, strict=True, ge=0, description="Seconds since t0 (default: now).")


def report_connection(
    engine: Engine, settings: Settings, tenant: str, execution_id: str, body: object
) -> tuple[Execution, list[ExecutionAlert]]:
    """A robot's connection state: OFFLINE or CONNECTIONBROKEN raises its ``silent`` alert at
    once (without waiting for SARPLAN_EXECUTION_SILENT_AFTER_S); ONLINE changes nothing. The
    execution, and the alerts raised now."""
    request: ConnectionReport = _parse(ConnectionReport, body)
    with session_scope(engine) as session:
        execution = _load_execution(session, tenant, execution_id, for_update=True)
        _require_active(execution)
        context = _context(session, execution, settings)
        if request.robot_id not in context.capacities_j:
            known = ", ".join(str(r) for r in sorted(context.capacities_j))
            raise InvalidScenarioError.single(
                ("robot_id",), f"no robot {request.robot_id} in the plan (robots {known})"
            )
        if request.connection_state == "ONLINE":
            return execution, []
        now = utcnow()
        t_s = request.t_s if request.t_s is not None else execution_seconds(execution, now)
        alert = alert_rules.Alert(
            "silent",
            alert_rules.subject_of(request.robot_id),
            request.robot_id,
            t_s,
            f"robot {request.robot_id}'s connection is {request.connection_state} (VDA 5050 connection)",
        )
        return execution, _raise(session, execution.id, [alert], now)
