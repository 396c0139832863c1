"""Response schemas of the API (requests are the planner's own Scenario and EnergyProfile)."""

from __future__ import annotations

import dataclasses
from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from app.db.models import MissionStatus, Role, utcnow
from app.planner import BestSoFar, EnergyProfile, StudyProgress, StudyRow, StudyStatus, Trial
from app.services.keys import CreatedKey, KeyInfo
from app.services.missions import MissionRecord
from app.services.profiles import StoredProfile
from app.services.studies import StudyRecord, StudySummary


class Progress(BaseModel):
    trying_fleet_size: int | None = Field(
        description="Fleet size whose model is being solved now (None between trials)."
    )
    trials_finished: int
    trials: list[Trial] = Field(description="Each fleet size tried so far and its outcome.")
    best: BestSoFar | None = Field(
        default=None,
        description=(
            "While the search runs: its best plan so far (fleet size and the smallest size not yet "
            "ruled out, completion and its proven lower bound). None before a first plan."
        ),
    )


class PlanSummary(BaseModel):
    status: str
    feasible: bool
    fleet_size: int | None
    completion_s: float | None
    explored_fraction: float
    optimal: bool


class MissionLinks(BaseModel):
    self: str
    plan: str
    plan_geojson: str
    cancel: str
    replans: str = Field(description="The replans of this mission (POST one there, GET the list).")
    study: str | None = Field(default=None, description="A study's point: the study.")


class MissionPublic(BaseModel):
    id: str
    name: str
    status: MissionStatus
    profile: str = Field(description="Name of the energy profile the mission uses.")
    parent_id: str | None = Field(default=None, description="A replan: the mission it continues.")
    study_id: str | None = Field(default=None, description="A study's point: the study it belongs to.")
    study_index: int | None = Field(
        default=None, description="A study's point: its index in the study's grid."
    )
    progress: Progress
    attempt: int = Field(description="How many times a worker has started this mission.")
    worker: str | None = Field(
        default=None, description="'<node>:<pid>' of the process running the mission (while it runs)."
    )
    heartbeat_at: datetime | None = Field(
        default=None, description="When the running process last renewed its lease."
    )
    heartbeat_age_s: float | None = Field(
        default=None,
        description=(
            "Seconds since that heartbeat, while the mission runs. A live mission renews every "
            "SARPLAN_HEARTBEAT_INTERVAL_S; one whose age passes its lease is being recovered."
        ),
    )
    lease_expires_at: datetime | None = Field(
        default=None,
        description="While running: when a reconciler may give the mission to another process.",
    )
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    error: dict[str, Any] | None = Field(
        default=None, description="RFC 9457 problem document when the mission failed."
    )
    result: PlanSummary | None = Field(
        default=None, description="Summary of the plan once the mission succeeded."
    )
    links: MissionLinks

    @classmethod
    def of(cls, record: MissionRecord) -> MissionPublic:
        mission = record.mission
        base = f"/missions/{mission.id}"
        plan = record.plan
        active = record.status in (MissionStatus.running, MissionStatus.canceling)
        return cls(
            id=mission.id,
            name=mission.name,
            status=record.status,
            parent_id=mission.parent_id,
            study_id=mission.study_id,
            study_index=mission.study_index,
            profile=", ".join(str(p["name"]) for p in mission.profiles or [mission.profile]),
            progress=Progress(
                trying_fleet_size=mission.trying_fleet_size,
                trials_finished=len(record.trials),
                trials=record.trials,
                best=BestSoFar.model_validate(mission.best_so_far) if mission.best_so_far else None,
            ),
            attempt=mission.attempt,
            worker=mission.worker if active else None,
            heartbeat_at=mission.heartbeat_at,
            heartbeat_age_s=(
                round((utcnow() - mission.heartbeat_at).total_seconds(), 3)
                if active and mission.heartbeat_at is not None
                else None
            ),
            lease_expires_at=mission.lease_expires_at if active else None,
            created_at=mission.created_at,
            started_at=mission.started_at,
            finished_at=mission.finished_at,
            error=mission.error,
            result=PlanSummary(
                status=plan.status,
                feasible=plan.feasible,
                fleet_size=plan.fleet_size,
                completion_s=plan.completion_s,
                explored_fraction=plan.explored_fraction,
                optimal=plan.optimal,
            )
            if plan is not None
            else None,
            links=MissionLinks(
                self=base,
                plan=f"{base}/plan",
                plan_geojson=f"{base}/plan.geojson",
                cancel=f"{base}/cancel",
                replans=f"{base}/replans",
                study=f"/studies/{mission.study_id}" if mission.study_id is not None else None,
            ),
        )


class MissionPage(BaseModel):
    items: list[MissionPublic]
    next_cursor: str | None = Field(description="Pass as ?cursor= for the next page; None at the end.")


class StudyPointPublic(StudyRow):
    """A row of the study's table, with the point's mission."""

    mission_id: str
    mission: str = Field(description="The point's mission (its plan at .../plan).")


class FigureLinks(BaseModel):
    svg: str
    png: str


class StudyLinks(BaseModel):
    self: str
    cancel: str
    missions: str = Field(description="The study's point missions (GET /missions?study_id=).")
    figures: dict[str, FigureLinks] = Field(description="Each figure of the study, as SVG and PNG.")


def _study_links(study_id: str, figures: list[str]) -> StudyLinks:
    base = f"/studies/{study_id}"
    return StudyLinks(
        self=base,
        cancel=f"{base}/cancel",
        missions=f"/missions?study_id={study_id}",
        figures={
            name: FigureLinks(svg=f"{base}/figures/{name}.svg", png=f"{base}/figures/{name}.png")
            for name in figures
        },
    )


class StudySummaryPublic(BaseModel):
    id: str
    name: str
    status: StudyStatus = Field(
        description=(
            "From the points: queued (none started), running, succeeded (every point finished; "
            "failed points included, see progress.failed and each row), canceling, canceled."
        )
    )
    progress: StudyProgress
    created_at: datetime
    canceled_at: datetime | None = Field(description="When a cancel of the study was asked.")
    finished_at: datetime | None = Field(description="When its last point finished (all finished).")
    links: StudyLinks

    @classmethod
    def of(cls, summary: StudySummary) -> StudySummaryPublic:
        return cls(
            id=summary.study.id,
            name=summary.study.name,
            status=summary.status,
            progress=summary.progress,
            created_at=summary.study.created_at,
            canceled_at=summary.study.canceled_at,
            finished_at=summary.finished_at,
            links=_study_links(summary.study.id, summary.figures),
        )


class StudyPublic(StudySummaryPublic):
    parameters: list[str] = Field(description="The keys of vary, in their order.")
    curve_fleet_sizes: list[int] | None
    table: list[StudyPointPublic] = Field(
        description="One row per point, in grid order (the keys' product, the last key fastest)."
    )
    figures: list[str]

    @classmethod
    def of_record(cls, record: StudyRecord) -> StudyPublic:
        table, study = record.table, record.study
        return cls(
            id=study.id,
            name=study.name,
            status=table.status,
            progress=table.progress,
            created_at=study.created_at,
            canceled_at=study.canceled_at,
            finished_at=record.finished_at,
            parameters=table.parameters,
            curve_fleet_sizes=table.curve_fleet_sizes,
            table=[
                StudyPointPublic(**row.model_dump(), mission_id=mission.id, mission=f"/missions/{mission.id}")
                for row, mission in zip(table.rows, record.points, strict=True)
            ],
            figures=table.figures,
            links=_study_links(study.id, table.figures),
        )


class StudyPage(BaseModel):
    items: list[StudySummaryPublic]
    next_cursor: str | None = Field(description="Pass as ?cursor= for the next page; None at the end.")


class ProfilePublic(EnergyProfile):
    read_only: bool = Field(description="The paper's profiles cannot be changed or deleted.")

    @classmethod
    def of(cls, stored: StoredProfile) -> ProfilePublic:
        return cls(**stored.profile.model_dump(), read_only=stored.read_only)


class KeyRequest(BaseModel):
    """A new key of the tenant."""

    model_config = ConfigDict(extra="forbid")

    role: Role
    label: str | None = Field(default=None, max_length=200, description="What the key is for.")


class KeyPublic(BaseModel):
    """An API key as listed: its id, the first 16 characters that name it, never the key."""

    id: int
    tenant: str
    role: Role
    label: str | None
    prefix: str
    created_at: datetime
    revoked_at: datetime | None

    @classmethod
    def of(cls, info: KeyInfo) -> KeyPublic:
        return cls(**dataclasses.asdict(info))


class KeyCreated(KeyPublic):
    key: str = Field(description="The key itself: shown in this answer only, store it now.")

    @classmethod
    def of_created(cls, created: CreatedKey) -> KeyCreated:
        return cls(**KeyPublic.of(created.info).model_dump(), key=created.key)


class Health(BaseModel):
    status: str
    checks: dict[str, str] = Field(default_factory=dict)
    access: str | None = Field(
        default=None,
        description=(
            "keys (API keys required), open-loopback (no key is active, reachable from this machine "
            "only), open-auth-off (no key is active and SARPLAN_AUTH=off), closed (no key is active "
            "on a public address: every request is refused), or unknown (the database is down)."
        ),
    )
    access_detail: str | None = Field(default=None, description="The access mode in words.")
