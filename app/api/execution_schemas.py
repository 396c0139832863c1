"""Response schemas of executions (issue 21). The execution now is the planner's own
:class:`ExecutionNow`; the rows are shown with their times as seconds since t0 and as UTC."""

from __future__ import annotations

from datetime import datetime, timedelta
from typing import Any

from pydantic import BaseModel, Field

from app.db.models import Execution, ExecutionAlert, ExecutionReport
from app.planner.types.execution import PLAN_BREAKING, ExecutionNow
from app.services.executions import ExecutionView, Stored


def wall_time(execution: Execution, t_s: float) -> datetime:
    """The wall-clock time of ``t_s`` seconds since t0 on the execution's clock."""
    return execution.started_at + timedelta(seconds=t_s / execution.time_scale)


class ExecutionLinks(BaseModel):
    self: str
    mission: str
    plan: str = Field(description="The plan followed now (the mission's, or an adopted replan's).")
    reports: str = Field(description="POST a batch of reports there; GET them back.")
    trails_geojson: str
    trails_csv: str
    replan: str = Field(description='POST {"from_execution": id} there to replan from the field.')


class AdoptedPlan(BaseModel):
    mission_id: str
    adopted_at: datetime
    t_s: float = Field(description="Seconds since t0.")


class AlertPublic(BaseModel):
    id: int
    kind: str = Field(
        description="silent, lost, fatal_error, battery_low, battery_dry, behind or completion_late."
    )
    robot_id: int | None = Field(description="The robot (None: the whole mission).")
    t_s: float = Field(description="When it became true, seconds since t0.")
    time: datetime = Field(description="The same as a wall-clock time (UTC).")
    raised_at: datetime = Field(description="When the service raised it.")
    reason: str
    breaks_plan: bool = Field(description="The plan no longer holds: a replan is suggested.")
    acknowledged_at: datetime | None
    acknowledged_by: str | None = Field(
        description="The acknowledging key ('key <id>'; 'open' without keys)."
    )

    @classmethod
    def of(cls, alert: ExecutionAlert, execution: Execution) -> AlertPublic:
        assert alert.id is not None
        return cls(
            id=alert.id,
            kind=alert.kind,
            robot_id=alert.robot_id,
            t_s=alert.t_s,
            time=wall_time(execution, alert.t_s),
            raised_at=alert.raised_at,
            reason=alert.reason,
            breaks_plan=alert.kind in PLAN_BREAKING,
            acknowledged_at=alert.acknowledged_at,
            acknowledged_by=alert.acknowledged_by,
        )


class ExecutionPublic(BaseModel):
    id: str
    mission_id: str
    plan_mission_id: str = Field(description="Whose plan the execution follows now.")
    status: str = Field(description="active or ended.")
    started_at: datetime = Field(description="Deployment time t0.")
    time_scale: float = Field(description="Execution seconds per wall-clock second (1 in the field).")
    ended_at: datetime | None
    created_at: datetime
    report_count: int
    last_report_at: datetime | None = Field(description="When the last batch was stored.")
    adopted: list[AdoptedPlan] = Field(description="Replans adopted, in turn.")
    links: ExecutionLinks

    @classmethod
    def fields_of(cls, e: Execution) -> dict[str, Any]:
        base = f"/executions/{e.id}"
        return {
            "id": e.id,
            "mission_id": e.mission_id,
            "plan_mission_id": e.plan_mission_id,
            "status": e.status,
            "started_at": e.started_at,
            "time_scale": e.time_scale,
            "ended_at": e.ended_at,
            "created_at": e.created_at,
            "report_count": e.report_count,
            "last_report_at": e.last_report_at,
            "adopted": [AdoptedPlan.model_validate(a) for a in e.adopted],
            "links": ExecutionLinks(
                self=base,
                mission=f"/missions/{e.mission_id}",
                plan=f"/missions/{e.plan_mission_id}/plan",
                reports=f"{base}/reports",
                trails_geojson=f"{base}/trails.geojson",
                trails_csv=f"{base}/trails.csv",
                replan=f"/missions/{e.plan_mission_id}/replans",
            ),
        }

    @classmethod
    def of(cls, e: Execution) -> ExecutionPublic:
        return cls(**cls.fields_of(e))


class ExecutionDetail(ExecutionPublic):
    now: ExecutionNow
    alerts: list[AlertPublic]
    replan_suggested: bool = Field(
        description="An alert since the plan followed was adopted means it no longer holds."
    )
    replan_reasons: list[str]

    @classmethod
    def of_view(cls, view: ExecutionView) -> ExecutionDetail:
        e = view.execution
        return cls(
            **cls.fields_of(e),
            now=view.now,
            alerts=[AlertPublic.of(a, e) for a in view.alerts],
            replan_suggested=bool(view.replan_reasons),
            replan_reasons=view.replan_reasons,
        )


class ReportPublic(BaseModel):
    robot_id: int
    seq: int
    t_s: float = Field(description="Seconds since t0.")
    time: datetime
    x_m: float = Field(description="As reported, in the plan's local frame [m].")
    y_m: float
    col: int = Field(description="The free cell it is tracked at.")
    row: int
    on_obstacle: bool = Field(description="The position is not in a free cell (tracked at the nearest).")
    battery_j: float
    state: str
    explored_cells: list[list[int]] | None
    errors: list[dict[str, Any]] | None
    received_at: datetime

    @classmethod
    def of(cls, r: ExecutionReport, execution: Execution) -> ReportPublic:
        return cls(
            robot_id=r.robot_id,
            seq=r.seq,
            t_s=r.t_s,
            time=wall_time(execution, r.t_s),
            x_m=r.x_m,
            y_m=r.y_m,
            col=r.col,
            row=r.row,
            on_obstacle=r.on_obstacle,
            battery_j=r.battery_j,
            state=r.state,
            explored_cells=r.explored_cells,
            errors=r.errors,
            received_at=r.received_at,
        )


class ReportPage(BaseModel):
    items: list[ReportPublic]
    next_cursor: str | None = Field(description="Pass as ?cursor= for the next page (None: the last).")


class ReportsStored(BaseModel):
    stored: int = Field(description="Reports stored now.")
    duplicates: int = Field(
        description="Reports already stored (same robot and seq, same content): not stored again."
    )
    alerts: list[AlertPublic] = Field(description="Alerts these reports raised.")

    @classmethod
    def of(cls, stored: Stored) -> ReportsStored:
        return cls(
            stored=stored.stored,
            duplicates=stored.duplicates,
            alerts=[AlertPublic.of(a, stored.execution) for a in stored.alerts],
        )
