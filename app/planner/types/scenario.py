"""The scenario: what a mission request says, validated field by field.

Frames: the local frame is metres with its origin at the area's south-west corner, x east and
y north. A rectangular area lives directly in that frame (optionally georeferenced by the
lon/lat of its south-west corner); a GeoJSON polygon area (WGS84 lon/lat) is projected to a local
azimuthal-equidistant frame centred on the polygon and shifted so that the south-west corner of its
bounding box is the origin (see :mod:`app.planner.compile.geo`). A polygon ring whose longitudes span
more than 180 degrees is read as crossing the antimeridian (see :mod:`app.planner.compile.grid`).

Every number must be finite: ``Infinity`` and ``NaN`` (which Python's json reads) are refused in
every field. The published JSON schema states every rule the validators enforce, except those
that compare two values: TRT at least one epoch, a closed ring's first and last positions, the
mission's times within the years 1-9999 (and what Python's calendar refuses of RFC 3339: a leap
second, year 0), and the size limits of the service
(:class:`app.planner.types.limits.PlannerLimits`, checked by :func:`parse_scenario`).
"""

from __future__ import annotations

import math
import re
from datetime import UTC, datetime, timedelta
from fractions import Fraction
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from app.planner.types.errors import FieldIssue, InvalidScenarioError, LimitExceededError
from app.planner.types.limits import PlannerLimits
from app.planner.types.profiles import EnergyProfile
from app.planner.types.timebase import epoch_fraction, exact, instants


def not_bool(value: object) -> object:
    """JSON true/false are not numbers (pydantic would read them as 1 and 0). Number fields
    are strict floats, which take integers but not booleans; integer fields take this check, so
    that 2.0 stays an integer as in JSON Schema."""
    if isinstance(value, bool):
        raise ValueError("Input should be a valid integer, not true or false")
    return value


PositiveM = Annotated[float, Field(strict=True, gt=0)]
FiniteM = Annotated[float, Field(strict=True)]
Lon = Annotated[float, Field(strict=True, ge=-180, le=180)]
Lat = Annotated[float, Field(strict=True, ge=-90, le=90)]
Position = tuple[Lon, Lat]
"""An RFC 7946 position: [lon, lat] in degrees."""
Ring = Annotated[list[Position], Field(min_length=4, description="A closed ring: first == last.")]
CellIndex = Annotated[int, Field(ge=0), BeforeValidator(not_bool)]

# RFC 3339 sec. 5.6 (the JSON schema's "date-time"), the offset made optional here only to name
# its absence.
_DATE_TIME = re.compile(r"\d{4}-\d{2}-\d{2}[Tt]\d{2}:\d{2}:\d{2}(?:\.\d+)?(?P<offset>[Zz]|[+-]\d{2}:\d{2})?")
_NAIVE = "a time without a UTC offset names no instant: end it with Z or +hh:mm, e.g. 2026-05-01T08:00:00Z"


def date_time(value: object) -> object:
    """An RFC 3339 date-time string (as the published schema's ``format: date-time`` says) with
    its UTC offset, read as an aware datetime. Numbers (which pydantic would read as Unix times)
    and naive times are refused."""
    if isinstance(value, datetime):
        if value.utcoffset() is None:
            raise ValueError(_NAIVE)
        return value
    if not isinstance(value, str):
        raise ValueError("give an ISO 8601 date-time string with a UTC offset, e.g. 2026-05-01T08:00:00Z")
    match = _DATE_TIME.fullmatch(value)
    if match is None:
        raise ValueError(f"{value!r} is not an RFC 3339 date-time such as 2026-05-01T08:00:00Z")
    if match["offset"] is None:
        raise ValueError(_NAIVE)
    try:
        return datetime.fromisoformat(value.upper())
    except ValueError as exc:
        raise ValueError(f"{value!r} is not a valid date-time ({exc})") from None


StartTime = Annotated[datetime, BeforeValidator(date_time)]

EnergyHorizon = Literal["trt", "completion", "last_move"]
"""Until when eq. 8 draws the fixed power (P_RX + P_idle) of a robot (:mod:`app.planner.compile.horizon`)."""

ENERGY_HORIZON_DESCRIPTION = (
    'Until when the robots draw their fixed power (P_RX + P_idle): "trt" (default, the paper\'s '
    'eq. 8) every robot to the last instant of TRT; "completion" robots are recalled or powered '
    'down once the target is met, so every robot draws to the completion instant; "last_move" '
    "each robot is powered down after its own last move and draws to that move. With "
    '"completion" and "last_move" the plan ends when the target is met.'
)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class LonLat(_Strict):
    """A WGS84 position in degrees."""

    lon: Lon
    lat: Lat


class LocalPoint(_Strict):
    """A position in the local frame [m]."""

    x_m: FiniteM
    y_m: FiniteM


class GeoJSONPolygon(_Strict):
    """An RFC 7946 Polygon: rings of [lon, lat] positions, the first exterior, the rest holes."""

    type: Literal["Polygon"]
    coordinates: list[Ring] = Field(min_length=1)

    @field_validator("coordinates")
    @classmethod
    def _rings(cls, rings: list[list[tuple[float, float]]]) -> list[list[tuple[float, float]]]:
        for i, ring in enumerate(rings):
            if tuple(ring[0]) != tuple(ring[-1]):
                raise ValueError(f"ring {i} is not closed: first and last positions differ")
        return rings


class RectangleArea(_Strict):
    """A rectangle ``width_m`` x ``height_m`` with its south-west corner at the local origin."""

    width_m: PositiveM
    height_m: PositiveM
    origin: LonLat | None = Field(
        default=None, description="lon/lat of the south-west corner, to georeference output."
    )


class PolygonArea(_Strict):
    """A GeoJSON Polygon in WGS84 lon/lat; interior rings are no-go holes."""

    polygon: GeoJSONPolygon


class RectangleObstacle(_Strict):
    """An axis-aligned rectangle in the local frame; its south-west corner is (x_m, y_m)."""

    x_m: FiniteM
    y_m: FiniteM
    width_m: PositiveM
    height_m: PositiveM


def _given(*names: str) -> dict[str, Any]:
    """JSON schema: each of ``names`` is present and a number (null counts as absent)."""
    return {"required": list(names), "properties": {n: {"type": "number"} for n in names}}


def _one_position_schema(schema: dict[str, Any]) -> None:
    # _one_position below, as JSON schema: x_m and y_m without lon/lat, or lon and lat without x/y.
    schema["oneOf"] = [
        {**_given("x_m", "y_m"), "not": {"anyOf": [_given("lon"), _given("lat")]}},
        {**_given("lon", "lat"), "not": {"anyOf": [_given("x_m"), _given("y_m")]}},
    ]


class StartPoint(_Strict):
    """Where every robot starts: local x_m/y_m, or lon/lat for a georeferenced area."""

    model_config = ConfigDict(json_schema_extra=_one_position_schema)

    x_m: FiniteM | None = None
    y_m: FiniteM | None = None
    lon: Lon | None = None
    lat: Lat | None = None

    @model_validator(mode="after")
    def _one_position(self) -> StartPoint:
        local = self.x_m is not None and self.y_m is not None
        geo = self.lon is not None and self.lat is not None
        partial = (self.x_m is None) != (self.y_m is None) or (self.lon is None) != (self.lat is None)
        if partial or local == geo:
            raise ValueError("give the position either as x_m and y_m or as lon and lat")
        return self


class BaseStation(StartPoint):
    """Cellular base station (a position like the start). With it, P_TX grows with distance:
    P_TX(d) = P_TX * (max(d, d0) / d0) ** n."""

    reference_distance_m: PositiveM = 50.0
    path_loss_exponent: float = Field(strict=True, default=2.0, ge=0, le=10)


def _tag_by_key(key: str, present: str, absent: str) -> Any:
    def pick(value: Any) -> str:
        has = key in value if isinstance(value, dict) else hasattr(value, key)
        return present if has else absent

    return Discriminator(pick)


def _tag_profile(value: Any) -> str:
    return "Name" if isinstance(value, str) else "Inline"


AreaSpec = Annotated[
    Annotated[RectangleArea, Tag("Rectangle")] | Annotated[PolygonArea, Tag("Polygon")],
    _tag_by_key("polygon", "Polygon", "Rectangle"),
]
ObstacleSpec = Annotated[
    Annotated[RectangleObstacle, Tag("Rectangle")] | Annotated[GeoJSONPolygon, Tag("GeoJSON")],
    _tag_by_key("type", "GeoJSON", "Rectangle"),
]
ProfileSpec = Annotated[
    Annotated[str, Tag("Name")] | Annotated[EnergyProfile, Tag("Inline")],
    Discriminator(_tag_profile),
]


class Fleet(_Strict):
    """The fleet: one energy profile (a name or inline) and the total fleet size TFS."""

    profile: ProfileSpec = Field(description="A profile name or an inline profile.")
    available: Annotated[int, BeforeValidator(not_bool)] = Field(
        ge=1, description="Total fleet size TFS: robots that may be sent."
    )


class FleetEntry(_Strict):
    """One robot type of a mixed fleet: its profile, how many may be sent, what each costs."""

    profile: ProfileSpec = Field(description="A profile name or an inline profile.")
    available: Annotated[int, BeforeValidator(not_bool)] = Field(
        ge=1, description="Robots of this type that may be sent."
    )
    cost: float = Field(strict=True, default=1.0, gt=0, description="Cost of sending one robot of this type.")


FleetObjective = Literal["robots", "cost"]

MAX_FLEET_ENTRIES = 8


class MixedFleet(_Strict):
    """Several robot types. The answer is a composition (how many of each entry), the first in
    ``objective`` order that meets the target: "robots", fewest robots, then least total cost,
    then earliest completion; "cost", least total cost, then fewest robots, then earliest
    completion."""

    mix: list[FleetEntry] = Field(min_length=1, max_length=MAX_FLEET_ENTRIES)
    objective: FleetObjective = "robots"

    @field_validator("mix")
    @classmethod
    def _distinct_profiles(cls, mix: list[FleetEntry]) -> list[FleetEntry]:
        seen: dict[str, int] = {}
        for i, entry in enumerate(mix):
            name = entry.profile if isinstance(entry.profile, str) else entry.profile.name
            if name in seen:
                raise _ScenarioIssues(
                    [
                        FieldIssue(
                            ("fleet", "mix", i, "profile"),
                            f"profile {name!r} is already entry {seen[name]}: give each type once",
                        )
                    ]
                )
            seen[name] = i
        return mix

    @property
    def available(self) -> int:
        """TFS: robots of every type together."""
        return sum(entry.available for entry in self.mix)


FleetSpec = Annotated[
    Annotated[Fleet, Tag("Single")] | Annotated[MixedFleet, Tag("Mixed")],
    _tag_by_key("mix", "Mixed", "Single"),
]


class LaunchPoint(StartPoint):
    """A place where robots are unloaded: each deployed robot starts at one launch point."""

    name: str | None = Field(default=None, min_length=1, max_length=100)
    max_robots: Annotated[int, Field(ge=1), BeforeValidator(not_bool)] | None = Field(
        default=None, description="Most robots that may start here (no limit when absent)."
    )


MAX_LAUNCH_POINTS = 20


Formulation = Literal["default", "paper"]


class SolverOptions(_Strict):
    """Options for each MILP solve of the fleet search."""

    time_limit_s: float = Field(
        strict=True, default=120.0, gt=0, allow_inf_nan=False, description="Per trial."
    )
    coverage_time_limit_s: float = Field(
        strict=True,
        default=5.0,
        gt=0,
        allow_inf_nan=False,
        description=(
            "When every fleet size is ruled out: the time spent on the best-effort plan of all "
            "TFS robots and the proven bound on what they can explore (max_explorable_fraction "
            "and its upper bound). The answer 'infeasible' is proven before this starts."
        ),
    )

    explain_time_limit_s: float = Field(
        strict=True,
        default=5.0,
        gt=0,
        allow_inf_nan=False,
        description=(
            "When every fleet size is ruled out, after the best-effort plan: the time spent on the "
            "explanation (the shortest TRT that the fleet meets ERR with, the binding resource). "
            "What it does not decide by then is reported as a bound."
        ),
    )
    mip_rel_gap: float = Field(strict=True, default=0.0, ge=0, lt=1)
    threads: Annotated[int, BeforeValidator(not_bool)] = Field(default=1, ge=1, le=64)
    max_nodes: Annotated[int, Field(ge=1), BeforeValidator(not_bool)] | None = Field(
        default=None,
        description=(
            "Branch-and-bound nodes of each MILP solve (HiGHS mip_max_nodes): a work limit that "
            "gives the same answer on any machine. A solve stopped by it reports like one "
            "stopped by its time limit."
        ),
    )
    formulation: Formulation = Field(
        default="default",
        description=(
            "'default': counting bounds, a constructive plan, then the MILP only where a gap "
            "remains; 'paper': the RP MILP of the paper for every fleet size (the reference)."
        ),
    )
    seed: Annotated[int, BeforeValidator(not_bool)] = Field(
        default=0, ge=0, description="Seed of the randomised constructive plan."
    )


def _rectangle_rules_schema(schema: dict[str, Any]) -> None:
    # Two rules of _consistency below, as JSON schema: a rectangle area takes no GeoJSON
    # obstacle, and lon/lat positions need its origin.
    rectangle: dict[str, Any] = {"not": {"required": ["polygon"]}}
    no_origin = {"not": {"required": ["origin"], "properties": {"origin": {"type": "object"}}}}
    lonlat = {"not": {"type": "object", **_given("lon")}}
    schema["allOf"] = [
        {
            "if": {"required": ["area"], "properties": {"area": rectangle}},
            "then": {"properties": {"obstacles": {"items": {"not": {"required": ["type"]}}}}},
        },
        {
            "if": {"required": ["area"], "properties": {"area": {"allOf": [rectangle, no_origin]}}},
            "then": {
                "properties": {
                    "start": lonlat,
                    "base_station": lonlat,
                    "launch_points": {"items": lonlat},
                }
            },
        },
        {
            "not": {
                "required": ["start", "launch_points"],
                "properties": {"start": {"type": "object"}, "launch_points": {"type": "array"}},
            }
        },
    ]


class Scenario(_Strict):
    """A mission request: the area, the fleet and the targets (ERR, TRT)."""

    model_config = ConfigDict(json_schema_extra=_rectangle_rules_schema)

    name: str = Field(min_length=1, max_length=200)
    description: str | None = Field(default=None, max_length=5000)
    area: AreaSpec
    cell_size_m: PositiveM
    speed_mps: PositiveM
    epoch_s: PositiveM | None = Field(
        default=None, description="Epoch length [s]; default cell_size_m / speed_mps."
    )
    start: StartPoint | None = Field(
        default=None,
        description="Start point; default the centre of the free cell with lowest (row, col).",
    )
    launch_points: list[LaunchPoint] | None = Field(
        default=None,
        min_length=1,
        max_length=MAX_LAUNCH_POINTS,
        description=(
            "Several start points: each robot starts at one of them (the planner chooses, within "
            "max_robots). Not with start."
        ),
    )
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    blocked_cells: list[tuple[CellIndex, CellIndex]] = Field(
        default_factory=list, description="Cells removed from the grid, as [col, row]."
    )
    base_station: BaseStation | None = None
    exploration_rate: float = Field(
        strict=True, gt=0, le=1, description="ERR, the fraction of free cells to explore."
    )
    target_response_time_s: PositiveM = Field(description="TRT [s].")
    fleet: FleetSpec
    connectivity: Literal[4, 8] = 8
    energy_horizon: EnergyHorizon = Field(default="trt", description=ENERGY_HORIZON_DESCRIPTION)
    start_time: StartTime | None = Field(
        default=None,
        description=(
            "Deployment time t_1, ISO 8601 (RFC 3339) with a UTC offset or Z: every output then "
            "carries absolute times, instant i at start_time + (i - 1) epoch_s."
        ),
    )
    solver: SolverOptions = Field(default_factory=SolverOptions)

    @property
    def epoch(self) -> Fraction:
        """The epoch length [s], exact (see :mod:`app.planner.types.timebase`)."""
        return epoch_fraction(self.cell_size_m, self.speed_mps, self.epoch_s)

    @property
    def epoch_length_s(self) -> float:
        """The epoch as a float (inf when it is beyond a float's range)."""
        try:
            return float(self.epoch)
        except OverflowError:
            return math.inf

    @model_validator(mode="after")
    def _consistency(self) -> Scenario:
        issues: list[FieldIssue] = []
        if self.epoch > 0 and instants(self.target_response_time_s, self.epoch) < 1:
            issues.append(
                FieldIssue(
                    ("target_response_time_s",),
                    f"{self.target_response_time_s:g} s is shorter than one epoch ({self.epoch_length_s:g} s)"
                    if math.isfinite(self.epoch_length_s)
                    else f"{self.target_response_time_s:g} s is shorter than one epoch "
                    "(cell_size_m / speed_mps is beyond any number of seconds a float holds)",
                )
            )
        if self.start is not None and self.launch_points is not None:
            issues.append(FieldIssue(("launch_points",), "give either start or launch_points, not both"))
        if self.start_time is not None and not _representable(self.start_time, self.target_response_time_s):
            issues.append(
                FieldIssue(
                    ("start_time",),
                    f"the mission's times, from {self.start_time.isoformat()} to target_response_time_s "
                    f"({self.target_response_time_s:g} s) later, must lie within the years 1 to 9999 in UTC",
                )
            )
        names: dict[str, int] = {}
        for i, launch in enumerate(self.launch_points or []):
            if launch.name is None:
                continue
            if launch.name in names:
                issues.append(
                    FieldIssue(
                        ("launch_points", i, "name"),
                        f"{launch.name!r} is already the name of launch point {names[launch.name]}",
                    )
                )
            names.setdefault(launch.name, i)
        if isinstance(self.area, RectangleArea):
            for i, obstacle in enumerate(self.obstacles):
                if not isinstance(obstacle, RectangleObstacle):
                    issues.append(
                        FieldIssue(
                            ("obstacles", i),
                            "a GeoJSON obstacle needs a polygon area; use a local rectangle here",
                        )
                    )
            points: list[tuple[tuple[str | int, ...], StartPoint | None]] = [
                (("start",), self.start),
                (("base_station",), self.base_station),
            ]
            points += [(("launch_points", i), p) for i, p in enumerate(self.launch_points or [])]
            for loc, point in points:
                if point is not None and point.lon is not None and self.area.origin is None:
                    issues.append(
                        FieldIssue(
                            loc,
                            "lon/lat needs a georeferenced area (area.origin); give x_m and y_m",
                        )
                    )
        if issues:
            raise _ScenarioIssues(issues)
        return self


def _representable(start_time: datetime, seconds: float) -> bool:
    """Every instant from ``start_time`` to ``seconds`` later (and a second more, for the rounding
    of instant times) is a datetime in UTC."""
    try:
        start_time.astimezone(UTC) + timedelta(seconds=seconds + 1)
    except OverflowError:
        return False
    return True


class _ScenarioIssues(ValueError):
    def __init__(self, issues: list[FieldIssue]) -> None:
        super().__init__("; ".join(f"{i.field}: {i.message}" for i in issues))
        self.issues = issues


def _loc(raw: tuple[int | str, ...]) -> tuple[str | int, ...]:
    # pydantic puts the union member's class name in the path; users never typed it.
    return tuple(p for p in raw if not (isinstance(p, str) and (p[:1].isupper() or "[" in p)))


def parse_scenario(data: object, limits: PlannerLimits | None = None) -> Scenario:
    """Validate a scenario document; raise :class:`InvalidScenarioError` naming each bad field,
    or :class:`LimitExceededError` when its size is above ``limits`` (see
    :func:`check_input_sizes`; default limits when None)."""
    scenario = _validate(data)
    check_input_sizes(scenario, limits or PlannerLimits())
    return scenario


def cells_spanning(length_m: float, cell_size_m: float) -> int:
    """Cells of side ``cell_size_m`` covering [0, length_m] (at least one)."""
    return max(1, math.ceil(exact(length_m) / exact(cell_size_m)))


def check_input_sizes(scenario: Scenario, limits: PlannerLimits) -> None:
    """The size limits that need no geometry, in O(size of the input): obstacles, blocked cells,
    GeoJSON positions, and the bounding grid of a rectangle area (a polygon area's grid is known
    once projected, and checked then, before rasterising: :func:`app.planner.compile.grid.build_grid`)."""
    if len(scenario.obstacles) > limits.max_obstacles:
        n = len(scenario.obstacles)
        raise LimitExceededError.of(("obstacles",), f"{n} obstacles", limits.max_obstacles, "max_obstacles")
    if len(scenario.blocked_cells) > limits.max_blocked_cells:
        n = len(scenario.blocked_cells)
        what = f"{n} blocked cells"
        raise LimitExceededError.of(("blocked_cells",), what, limits.max_blocked_cells, "max_blocked_cells")
    rings: list[tuple[tuple[str | int, ...], GeoJSONPolygon]] = []
    if isinstance(scenario.area, PolygonArea):
        rings.append((("area", "polygon", "coordinates"), scenario.area.polygon))
    rings.extend(
        (("obstacles", i, "coordinates"), o)
        for i, o in enumerate(scenario.obstacles)
        if isinstance(o, GeoJSONPolygon)
    )
    total = 0
    for loc, polygon in rings:
        total += sum(len(ring) for ring in polygon.coordinates)
        if total > limits.max_polygon_vertices:
            what = f"{total} polygon positions (area and obstacle rings together) up to here"
            raise LimitExceededError.of(loc, what, limits.max_polygon_vertices, "max_polygon_vertices")
    if isinstance(scenario.area, RectangleArea):
        s = scenario.cell_size_m
        longest_m = max(scenario.area.width_m, scenario.area.height_m)
        if not math.isfinite(longest_m / s):
            what = f"an area {longest_m:g} m across in cells of {s:g} m is more cells than a float counts"
            raise LimitExceededError.of(("cell_size_m",), what, limits.max_grid_cells, "max_grid_cells")
        check_grid_cells(
            cells_spanning(scenario.area.width_m, s), cells_spanning(scenario.area.height_m, s), s, limits
        )


def check_grid_cells(cols: int, rows: int, cell_size_m: float, limits: PlannerLimits) -> None:
    """The bounding grid's cells against ``max_grid_cells``."""
    if cols * rows > limits.max_grid_cells:
        what = f"the area spans {cols} x {rows} = {cols * rows} cells of {cell_size_m:g} m (use larger cells)"
        raise LimitExceededError.of(("cell_size_m",), what, limits.max_grid_cells, "max_grid_cells")


def _validate(data: object) -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        issues: list[FieldIssue] = []
        for err in exc.errors():
            ctx_error = (err.get("ctx") or {}).get("error")
            if isinstance(ctx_error, _ScenarioIssues):
                issues.extend(ctx_error.issues)
                continue
            message = err["msg"]
            if err["type"] == "value_error" and ctx_error is not None:
                message = str(ctx_error)
            if err["type"] == "extra_forbidden":
                message = "unknown field"
            elif err["type"] == "missing":
                message = "field required"
            issues.append(FieldIssue(_loc(err["loc"]), message))
        raise InvalidScenarioError(_dedupe(issues)) from None


def _dedupe(issues: list[FieldIssue]) -> list[FieldIssue]:
    seen: set[tuple[tuple[str | int, ...], str]] = set()
    out = []
    for issue in issues:
        key = (issue.loc, issue.message)
        if key not in seen:
            seen.add(key)
            out.append(issue)
    return out
