"""Where each robot is at each instant, and its battery: the paths of a plan or a curve."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class _Value(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


CLOCK_DESCRIPTION = "start_time + time_s, ISO 8601 in UTC (None when the scenario has no start_time)."


class PathPoint(_Value):
    instant: int = Field(description="1-based instant index.")
    time_s: float = Field(description="Seconds since deployment.")
    time: str | None = Field(
        default=None, description=CLOCK_DESCRIPTION, json_schema_extra={"format": "date-time"}
    )
    col: int
    row: int
    x_m: float = Field(description="Cell centre, local frame.")
    y_m: float


class RobotPlan(_Value):
    robot_id: int = Field(description="1-based robot number.")
    profile: str | None = Field(
        default=None, description="The robot's energy profile (absent only from plans stored before mixes)."
    )
    launch_point: str | None = Field(
        default=None, description="The launch point the robot starts at (with launch_points)."
    )
    path: list[PathPoint]
    battery_j: list[float] = Field(description="Battery at each instant (eq. 8, in joules).")
    energy_used_j: float
    cells_explored: int = Field(description="Cells this robot explored first (sensing paid).")
