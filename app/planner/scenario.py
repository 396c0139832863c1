"""The scenario: what a mission request says, validated field by field.

Frames: the local frame is metres with its origin at the area's south-west corner, x east and
y north. A rectangular area lives directly in that frame (optionally georeferenced by the
lon/lat of its south-west corner); a GeoJSON polygon area (WGS84 lon/lat) is projected to a local
azimuthal-equidistant frame centred on the polygon and shifted so that the south-west corner of its
bounding box is the origin (see :mod:`app.planner.geo`).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from app.planner.errors import FieldIssue, InvalidScenarioError
from app.planner.profiles import EnergyProfile

PositiveM = Annotated[float, Field(gt=0, allow_inf_nan=False)]
FiniteM = Annotated[float, Field(allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class LonLat(_Strict):
    """A WGS84 position in degrees."""

    lon: float = Field(ge=-180, le=180)
    lat: float = Field(ge=-90, le=90)


class LocalPoint(_Strict):
    """A position in the local frame [m]."""

    x_m: FiniteM
    y_m: FiniteM


class GeoJSONPolygon(_Strict):
    """An RFC 7946 Polygon: rings of [lon, lat] positions, the first exterior, the rest holes."""

    type: Literal["Polygon"]
    coordinates: list[list[tuple[float, float]]] = Field(min_length=1)

    @field_validator("coordinates")
    @classmethod
    def _rings(cls, rings: list[list[tuple[float, float]]]) -> list[list[tuple[float, float]]]:
        for i, ring in enumerate(rings):
            if len(ring) < 4:
                raise ValueError(f"ring {i} needs at least 4 positions (a closed triangle)")
            if tuple(ring[0]) != tuple(ring[-1]):
                raise ValueError(f"ring {i} is not closed: first and last positions differ")
            for lon, lat in ring:
                if not (-180 <= lon <= 180 and -90 <= lat <= 90):
                    raise ValueError(f"ring {i} has a position outside lon/lat range: {lon}, {lat}")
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


class StartPoint(_Strict):
    """Where every robot starts: local x_m/y_m, or lon/lat for a georeferenced area."""

    x_m: FiniteM | None = None
    y_m: FiniteM | None = None
    lon: float | None = Field(default=None, ge=-180, le=180)
    lat: float | None = Field(default=None, ge=-90, le=90)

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
    path_loss_exponent: float = Field(default=2.0, ge=0, le=10)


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
    available: int = Field(ge=1, description="Total fleet size TFS: robots that may be sent.")


Formulation = Literal["default", "paper"]


class SolverOptions(_Strict):
    """Options for each MILP solve of the fleet search."""

    time_limit_s: float = Field(default=120.0, gt=0, allow_inf_nan=False, description="Per trial.")
    mip_rel_gap: float = Field(default=0.0, ge=0, lt=1)
    threads: int = Field(default=1, ge=1, le=64)
    max_nodes: int | None = Field(
        default=None,
        ge=1,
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
    seed: int = Field(default=0, ge=0, description="Seed of the randomised constructive plan.")


class Scenario(_Strict):
    """A mission request: the area, the fleet and the targets (ERR, TRT)."""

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
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    blocked_cells: list[tuple[int, int]] = Field(
        default_factory=list, description="Cells removed from the grid, as [col, row]."
    )
    base_station: BaseStation | None = None
    exploration_rate: float = Field(gt=0, le=1, description="ERR, the fraction of free cells to explore.")
    target_response_time_s: PositiveM = Field(description="TRT [s].")
    fleet: Fleet
    connectivity: Literal[4, 8] = 8
    solver: SolverOptions = Field(default_factory=SolverOptions)

    @property
    def epoch_length_s(self) -> float:
        return self.epoch_s if self.epoch_s is not None else self.cell_size_m / self.speed_mps

    @model_validator(mode="after")
    def _consistency(self) -> Scenario:
        issues: list[FieldIssue] = []
        if self.target_response_time_s < self.epoch_length_s * (1 - 1e-12):
            issues.append(
                FieldIssue(
                    ("target_response_time_s",),
                    f"{self.target_response_time_s:g} s is shorter than one epoch "
                    f"({self.epoch_length_s:g} s)",
                )
            )
        if isinstance(self.area, RectangleArea):
            for i, obstacle in enumerate(self.obstacles):
                if not isinstance(obstacle, RectangleObstacle):
                    issues.append(
                        FieldIssue(
                            ("obstacles", i),
                            "a GeoJSON obstacle needs a polygon area; use a local rectangle here",
                        )
                    )
            for name, point in (("start", self.start), ("base_station", self.base_station)):
                if point is not None and point.lon is not None and self.area.origin is None:
                    issues.append(
                        FieldIssue(
                            (name,),
                            "lon/lat needs a georeferenced area (area.origin); give x_m and y_m",
                        )
                    )
        if issues:
            raise _ScenarioIssues(issues)
        return self


class _ScenarioIssues(ValueError):
    def __init__(self, issues: list[FieldIssue]) -> None:
        super().__init__("; ".join(f"{i.field}: {i.message}" for i in issues))
        self.issues = issues


def _loc(raw: tuple[int | str, ...]) -> tuple[str | int, ...]:
    # pydantic puts the union member's class name in the path; users never typed it.
    return tuple(p for p in raw if not (isinstance(p, str) and (p[:1].isupper() or "[" in p)))


def parse_scenario(data: object) -> Scenario:
    """Validate a scenario document; raise :class:`InvalidScenarioError` naming each bad field."""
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
