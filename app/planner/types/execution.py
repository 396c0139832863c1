"""What robots in the field report during a mission's execution (issue 21), field by field.

The fields follow the ``state`` message of VDA 5050 v2 (see the README's mapping): the
position (``agvPosition``) flat as ``x_m``/``y_m`` in the plan's local frame or ``lon``/``lat``,
the battery (``batteryState``) as a charge in joules or a percentage of the profile's capacity,
and ``errors[].level`` as VDA 5050's ``errorLevel`` with two more levels (urgent, critical)
between its WARNING and FATAL. What needs the plan (a known robot, a position inside the area, a
time after the deployment, a battery within capacity) is checked by
:func:`app.planner.execution.ingest.normalise`.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator

from app.planner.types.errors import InvalidScenarioError
from app.planner.types.issues import field_issues
from app.planner.types.scenario import CellIndex, StartPoint, _Strict, date_time, not_bool

MAX_REPORTS_PER_BATCH = 1_000
MAX_CELLS_PER_REPORT = 10_000
MAX_ERRORS_PER_REPORT = 50

RobotState = Literal["exploring", "returning", "idle", "lost", "error"]
ErrorLevel = Literal["warning", "urgent", "critical", "fatal"]


class BatteryReading(_Strict):
    """The battery now: ``charge_j`` [J], or ``percent`` of the robot's profile capacity."""

    charge_j: float | None = Field(default=None, strict=True, ge=0, description="Charge left [J].")
    percent: float | None = Field(
        default=None, strict=True, ge=0, le=100, description="Charge left, % of the profile's battery_j."
    )

    @model_validator(mode="after")
    def _one_reading(self) -> BatteryReading:
        if (self.charge_j is None) == (self.percent is None):
            raise ValueError("give the battery either as charge_j or as percent")
        return self


class ReportedError(_Strict):
    """An error the robot reports (VDA 5050 ``errors[]``)."""

    level: ErrorLevel
    type: str | None = Field(default=None, max_length=100, description="VDA 5050 errorType.")
    description: str | None = Field(default=None, max_length=500)


class FieldReport(StartPoint):
    """One robot's state at one moment; its position as the start's, x_m/y_m or lon/lat."""

    robot_id: Annotated[int, Field(ge=1), BeforeValidator(not_bool)] = Field(
        description="The robot's id in the plan (RobotPlan.robot_id)."
    )
    seq: Annotated[int, Field(ge=0, le=2**53), BeforeValidator(not_bool)] = Field(
        description="The robot's report number (VDA 5050 headerId); (robot_id, seq) makes it idempotent."
    )
    timestamp: Annotated[datetime | None, BeforeValidator(lambda v: v if v is None else date_time(v))] = (
        Field(default=None, description="When the state was measured (RFC 3339, with its UTC offset).")
    )
    t_s: float | None = Field(
        default=None, strict=True, ge=0, description="Or: seconds since the deployment."
    )
    battery: BatteryReading
    state: RobotState
    explored_cells: list[tuple[CellIndex, CellIndex]] | None = Field(
        default=None,
        max_length=MAX_CELLS_PER_REPORT,
        description="Cells the robot has explored, as [col, row] (besides the one it is in).",
    )
    errors: list[ReportedError] = Field(default_factory=list, max_length=MAX_ERRORS_PER_REPORT)

    @model_validator(mode="after")
    def _one_time(self) -> FieldReport:
        if (self.timestamp is None) == (self.t_s is None):
            raise ValueError("give the time either as timestamp or as t_s")
        return self


class ReportBatch(_Strict):
    """Reports of one or more robots, stored all or none."""

    reports: list[FieldReport] = Field(min_length=1, max_length=MAX_REPORTS_PER_BATCH)


def parse_reports(data: object) -> ReportBatch:
    """Validate a batch of reports; InvalidScenarioError names each bad field (``reports.3.x_m``)."""
    try:
        return ReportBatch.model_validate(data)
    except ValidationError as exc:
        raise InvalidScenarioError(field_issues(exc)) from None


# --- the execution now (GET /executions/{id}) ---------------------------------------------------

AlertKind = Literal[
    "silent", "lost", "fatal_error", "battery_low", "battery_dry", "behind", "completion_late"
]
PLAN_BREAKING: frozenset[str] = frozenset({"lost", "fatal_error", "battery_dry", "completion_late"})
"""Alerts after which the plan no longer holds: the execution suggests a replan."""


class _Value(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TrackedPosition(_Value):
    col: int
    row: int
    x_m: float = Field(
        description="Local frame [m]: the cell centre for a planned position, as reported otherwise."
    )
    y_m: float
    on_obstacle: bool | None = Field(
        default=None, description="Reported positions: not in a free cell (tracked at the nearest free cell)."
    )


class RobotNow(_Value):
    """One robot of the execution now, against its plan."""

    robot_id: int
    state: RobotState | None = Field(description="As last reported (None: no report yet).")
    last_seq: int | None
    last_report_t_s: float | None = Field(description="Time of the last report, seconds since t0.")
    last_report_age_s: float | None = Field(description="Seconds since the last report's time.")
    planned: TrackedPosition | None = Field(
        description="Where the plan has it now (None: not in the plan followed)."
    )
    actual: TrackedPosition | None = Field(description="Where it last reported.")
    behind_epochs: int | None = Field(
        description=(
            "Epochs behind its path at its last report: the planned instant of that time less the "
            "instant of the path's point nearest its reported cell (ties: nearer in time); negative is ahead."
        )
    )
    battery_j: float | None = Field(description="As last reported [J].")
    battery_planned_j: float | None = Field(description="The plan's battery at the last report's time [J].")
    drain_w: float | None = Field(
        description="Measured drain [W]: from the plan's charge at its path's start to the last report."
    )
    battery_at_path_end_j: float | None = Field(
        description="The last reported charge less the measured drain to the path's last instant [J]."
    )
    path_end_s: float | None = Field(description="Time of the path's last instant, seconds since t0.")


class ExecutionNow(_Value):
    """The execution now: robots and mission against the plan followed."""

    now_s: float = Field(description="Seconds since t0 now.")
    robots: list[RobotNow]
    explored_cells: int = Field(
        description="Free cells reported explored: the cells reports were in and listed."
    )
    explored_fraction: float
    planned_explored_fraction: float = Field(description="The plan's explored share at now.")
    required_cells: int = Field(description="K (eq. 1).")
    target_met_s: float | None = Field(description="When the reports first reached K, seconds since t0.")
    projected_completion_s: float | None = Field(
        description=(
            "target_met_s once met; else the plan's completion delayed by how far the explored "
            "count is behind the plan's curve now (None: the plan followed has no completion)."
        )
    )
    target_response_time_s: float
