"""A replanning request: where the mission stands after ``elapsed_s``, as the field reports it.

Validated field by field here; the checks that need the parent mission's plan (robot ids,
positions in free cells, batteries within capacity, ``elapsed_s`` within the plan's horizon) are
made when the replan is compiled (:mod:`app.planner.compile.replan`).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, ValidationError, model_validator

from app.planner.types.errors import InvalidScenarioError
from app.planner.types.issues import field_issues
from app.planner.types.scenario import CellIndex, StartPoint, _Strict, not_bool

MAX_REPORTED_ROBOTS = 200
MAX_EXPLORED_CELLS = 250_000


class RobotReport(StartPoint):
    """One robot of the parent plan: active at a position with a battery, or lost."""

    robot_id: Annotated[int, Field(ge=1), BeforeValidator(not_bool)]
    status: Literal["active", "lost"]
    battery_j: float | None = Field(default=None, strict=True, ge=0, description="Battery now [J].")

    @model_validator(mode="after")
    def _one_position(self) -> RobotReport:
        has_position = any(v is not None for v in (self.x_m, self.y_m, self.lon, self.lat))
        if self.status == "lost":
            if has_position or self.battery_j is not None:
                raise ValueError("a lost robot has no position or battery: give robot_id and status only")
            return self
        if self.battery_j is None:
            raise ValueError("an active robot needs its battery_j")
        local = self.x_m is not None and self.y_m is not None
        geo = self.lon is not None and self.lat is not None
        partial = (self.x_m is None) != (self.y_m is None) or (self.lon is None) != (self.lat is None)
        if partial or local == geo:
            raise ValueError("give an active robot's position either as x_m and y_m or as lon and lat")
        return self


class ReplanRequest(_Strict):
    """The state of a mission in the field, to plan the rest of its horizon from."""

    elapsed_s: float = Field(strict=True, ge=0, description="Time since deployment [s].")
    robots: list[RobotReport] = Field(min_length=1, max_length=MAX_REPORTED_ROBOTS)
    explored_cells: list[tuple[CellIndex, CellIndex]] | Literal["as_planned"] = Field(
        default="as_planned",
        max_length=MAX_EXPLORED_CELLS,
        description=(
            "Cells explored so far as [col, row], or the cells the parent plan explored by elapsed_s."
        ),
    )
    reinforcements: bool = Field(
        default=False, description="Robots of the unused fleet may be sent from the launch points."
    )

    @model_validator(mode="after")
    def _distinct_ids(self) -> ReplanRequest:
        seen: set[int] = set()
        for robot in self.robots:
            if robot.robot_id in seen:
                raise ValueError(f"robot_id {robot.robot_id} is reported twice")
            seen.add(robot.robot_id)
        return self


def parse_replan(data: object) -> ReplanRequest:
    """Validate a replanning request; InvalidScenarioError names each bad field."""
    try:
        return ReplanRequest.model_validate(data)
    except ValidationError as exc:
        raise InvalidScenarioError(field_issues(exc)) from None
