"""Studies (issue 11): one base scenario planned at every point of a grid of parameter values.

A study request names a base scenario and, under ``vary``, the values to give some of its fields.
Each key of ``vary`` is a dotted path into the scenario document (``exploration_rate``,
``fleet.profile``, ``area.width_m``, ``solver.time_limit_s``); a key of several paths joined by
commas (``area.width_m,area.height_m``) sets them together, each of its values a list with one
value per path (for parameters that only make sense together, as pytest's parametrize does).
The points are the Cartesian product of the keys' values, in the order the keys appear, the last
key fastest; point ``i`` has ``index`` i (from 0) and ``parameters`` {key: value}.

The value types here are what the service and the command line show of a study: a row per point
(:class:`StudyRow`, built by :func:`app.planner.study.study_table`) and the table of them.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, JsonValue

from app.planner.types.errors import FieldIssue, InvalidScenarioError
from app.planner.types.plan import PlanStatus
from app.planner.types.scenario import not_bool

PROFILE_KEY = "fleet.profile"
"""The varied parameter the figures draw as one line per value, never as an axis."""

SEGMENT = r"[a-z_][a-z0-9_]*"
PATH = re.compile(rf"{SEGMENT}(?:\.{SEGMENT})*\Z")
"""A dotted path: field names of the scenario document (lower case, digits, underscores)."""


class InvalidStudyError(InvalidScenarioError):
    """The study cannot be planned as given; each issue names its field in the study request
    (``/vary/<key>/<i>`` for a value, ``/scenario/...`` for the base, ``/curves/...``)."""

    title = "Invalid study"

    def __init__(self, issues: list[FieldIssue]) -> None:
        super().__init__(issues)
        # Keys of vary hold dots themselves, so the detail names each field by its JSON pointer.
        self.detail = "; ".join(f"{i.pointer or '/'}: {i.message}" for i in self.issues)
        self.args = (self.detail,)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


FleetSize = Annotated[int, Field(ge=1), BeforeValidator(not_bool)]


class CurvesRequest(_Strict):
    """Coverage curves: for each fleet size, the most cells that many robots of the point's
    profile explore by each instant (the paper's Figs. 3 and 4)."""

    fleet_sizes: list[FleetSize] = Field(
        min_length=1, description="Distinct fleet sizes, each at most the service's max_fleet_size."
    )


VaryValues = Annotated[list[JsonValue], Field(min_length=1)]


class StudyRequest(_Strict):
    """``POST /studies`` and ``sarplan study``: a base scenario and the parameters to vary."""

    name: str = Field(min_length=1, max_length=200)
    scenario: dict[str, JsonValue] = Field(
        description="The base scenario (a mission document); each point sets the varied fields in it."
    )
    vary: dict[str, VaryValues] = Field(
        min_length=1,
        description=(
            "Dotted paths into the scenario (exploration_rate, fleet.profile, area.width_m, ...), "
            "each with the distinct values to plan; several paths joined by commas are set together, "
            "each value then a list of one value per path. The points are the Cartesian product in "
            "the keys' order, the last key fastest."
        ),
    )
    curves: CurvesRequest | None = Field(
        default=None, description="Explored cells per instant for these fleet sizes at every point."
    )


def key_paths(key: str) -> tuple[tuple[str, ...], ...]:
    """The dotted paths a ``vary`` key sets, each split into field names (no syntax check)."""
    return tuple(tuple(path.split(".")) for path in key.split(","))


def is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


PointStatus = Literal["queued", "running", "canceling", "succeeded", "failed", "canceled"]
"""A point's state: its mission's in the service; ``succeeded`` or ``failed`` on the command line."""

StudyStatus = Literal["queued", "running", "canceling", "succeeded", "canceled"]
"""Derived from the points: ``queued`` while none has started; ``running`` while some are not
finished; ``succeeded`` once every point has finished (``failed`` points included: each row says
how its point ended); ``canceling`` after a cancel while points are still stopping, then
``canceled``."""


class _Value(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PointError(_Value):
    """Why a point has no plan: its problem's title and detail."""

    title: str
    detail: str


class CurveValue(_Value):
    """One instant of a coverage curve, in percent of the point's free cells."""

    instant: int = Field(description="1-based instant index: instant i is epoch i - 1.")
    time_s: float
    explored_cells: int
    explored_percent: float = Field(description="Explored by this instant in the plan found [%].")
    upper_bound_cells: int
    upper_bound_percent: float = Field(description="Proven upper bound on the most by this instant [%].")


class StudyCurve(_Value):
    """A coverage curve of one point: the most cells ``fleet_size`` robots explore by each instant
    (the plan found, and the proven bound where they differ). The paths that achieve it are in the
    point's plan (``curves``)."""

    fleet_size: int
    profile: str
    proven: bool = Field(description="The plan found meets the upper bound at every instant.")
    time_limit_reached: bool
    message: str
    values: list[CurveValue]


class StudyRow(_Value):
    """One point of the study and how it ended."""

    index: int = Field(description="0-based place in the grid (the keys' product, last key fastest).")
    parameters: dict[str, JsonValue] = Field(description="The point's values, under the keys of vary.")
    profile: str = Field(description="The point's fleet profile (the mix's, joined by '+').")
    status: PointStatus
    plan_status: PlanStatus | None = Field(default=None, description="The plan's status once it exists.")
    feasible: bool | None = None
    fleet_size: int | None = Field(
        default=None, description="Robots of the answer (None when infeasible or not finished)."
    )
    fleet_size_proven_minimal: bool | None = Field(
        default=None, description="Fewer robots are proven not to do."
    )
    fleet_size_lower_bound: int | None = None
    exploration_rate: float | None = Field(default=None, description="The point's ERR (from its plan).")
    completion_s: float | None = None
    explored_percent: float | None = Field(
        default=None,
        description="100 x plan.explored_fraction: free cells explored by the last instant in the plan "
        "shown (for an infeasible point, the best-effort plan of the whole fleet).",
    )
    time_limit_reached: bool | None = None
    error: PointError | None = Field(default=None, description="A failed point: why.")
    curves: list[StudyCurve] | None = Field(default=None, description="When the study asks for curves.")


class StudyProgress(_Value):
    total: int
    finished: int = Field(description="Points that ended: succeeded, failed or canceled.")
    succeeded: int
    failed: int
    canceled: int
    running: int = Field(description="Points being planned (canceling ones included).")
    queued: int


class StudyTable(_Value):
    """What a study shows: its rows, in point order, and the figures it draws."""

    name: str
    parameters: list[str] = Field(description="The keys of vary, in their order.")
    curve_fleet_sizes: list[int] | None
    status: StudyStatus
    progress: StudyProgress
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    rows: list[StudyRow] = Field(alias="table", description="One row per point, in grid order.")
    figures: list[str] = Field(description="Names of the study's figures (GET .../figures/{name}.svg|png).")
