"""SQLModel tables. Alembic (``migrations/``) is the only thing that creates them.

Timestamps are timezone-aware UTC on both PostgreSQL and SQLite (see :class:`UTCDateTime`).
Large documents (the scenario, the plan, each trial) are JSON columns (JSONB on PostgreSQL);
the columns the API filters or summarises on are real columns.
"""

from __future__ import annotations

from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

import sqlalchemy as sa
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.engine import Dialect
from sqlmodel import Field, SQLModel

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}
SQLModel.metadata.naming_convention = NAMING_CONVENTION


class UTCDateTime(sa.types.TypeDecorator[datetime]):
    """Aware UTC datetimes in, aware UTC datetimes out (SQLite drops the zone otherwise)."""

    impl = sa.DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime; use datetime.now(UTC)")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


JSONDocument = sa.JSON().with_variant(JSONB(), "postgresql")


def utcnow() -> datetime:
    return datetime.now(UTC)


class MissionStatus(StrEnum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"
    canceling = "canceling"
    canceled = "canceled"

    @property
    def finished(self) -> bool:
        return self in FINISHED


class Role(StrEnum):
    """What an API key may do within its tenant (each role includes the ones before it)."""

    viewer = "viewer"
    """Read missions, plans and profiles."""
    operator = "operator"
    """Also create and cancel missions and manage the tenant's custom profiles."""
    admin = "admin"
    """Everything in the tenant."""
    robot = "robot"
    """Post field reports to the tenant's executions, and nothing else (operators and admins
    may post them too)."""

    def includes(self, other: Role) -> bool:
        if Role.robot in (self, other):
            return other is Role.robot and self is not Role.viewer
        order = _READ_TO_ADMIN
        return order.index(self) >= order.index(other)


_READ_TO_ADMIN = (Role.viewer, Role.operator, Role.admin)


SHARED_TENANT = "*"
"""The tenant of the built-in profiles, which every tenant reads and none may change. Tenant
names start with a letter or digit, so no tenant can be called this."""
DEFAULT_TENANT = "default"
"""The tenant of requests while the service runs open (no API key), and of missions and
profiles stored before tenants existed."""

FINISHED = frozenset({MissionStatus.succeeded, MissionStatus.failed, MissionStatus.canceled})
ACTIVE = frozenset({MissionStatus.queued, MissionStatus.running, MissionStatus.canceling})
_STATUS_CHECK = "status IN (" + ", ".join(f"'{s.value}'" for s in MissionStatus) + ")"
_ROLE_CHECK = "role IN (" + ", ".join(f"'{r.value}'" for r in Role) + ")"


class Tenant(SQLModel, table=True):
    """An organisation using the service: it owns missions, plans, custom profiles and keys."""

    __tablename__ = "tenants"

    name: str = Field(primary_key=True, max_length=64)
    created_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)
    served_at: datetime | None = Field(
        default=None,
        sa_type=UTCDateTime,
        description="When a planner last claimed one of its missions (fair share's round robin).",
    )


class ApiKey(SQLModel, table=True):
    """An API key: only its sha256 is stored; ``prefix`` (the key's first characters) names it in
    listings and logs."""

    __tablename__ = "api_keys"
    __table_args__ = (sa.CheckConstraint(_ROLE_CHECK, name="role"),)

    id: int | None = Field(default=None, primary_key=True)
    tenant: str = Field(max_length=64, foreign_key="tenants.name", index=True)
    role: str = Field(max_length=16)
    label: str | None = Field(default=None, max_length=200)
    prefix: str = Field(max_length=16, unique=True)
    key_hash: str = Field(max_length=64, description="sha256 (hex) of the whole key")
    created_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)
    revoked_at: datetime | None = Field(default=None, sa_type=UTCDateTime)


class Profile(SQLModel, table=True):
    """An energy profile; ``builtin`` rows are the paper's, seeded by a migration, read-only and
    shared (tenant :data:`SHARED_TENANT`); the others belong to one tenant."""

    __tablename__ = "profiles"

    tenant: str = Field(primary_key=True, max_length=64)
    name: str = Field(primary_key=True, max_length=64)
    builtin: bool = Field(default=False)
    document: dict[str, Any] = Field(sa_type=JSONDocument)
    created_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)
    updated_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)


class Study(SQLModel, table=True):
    """A study: a base scenario planned at every point of a grid of values. Each point is a
    mission (``missions.study_id``); the study's status is derived from theirs when it is read."""

    __tablename__ = "studies"
    __table_args__ = (
        sa.UniqueConstraint("tenant", "idempotency_key"),
        sa.Index("ix_studies_tenant_created_at_id", "tenant", "created_at", "id"),
    )

    id: str = Field(primary_key=True, max_length=36)
    tenant: str = Field(max_length=64, foreign_key="tenants.name")
    name: str = Field(max_length=200)
    request: dict[str, Any] = Field(sa_type=JSONDocument, description="The study request as accepted.")
    parameters: list[str] = Field(
        sa_type=JSONDocument,
        description="The keys of request.vary in order: they order the points (JSONB keeps no key order).",
    )
    request_hash: str = Field(max_length=64, description="sha256 of the canonical request body")
    idempotency_key: str | None = Field(
        default=None, max_length=255, description="Unique within the tenant (see __table_args__)."
    )
    created_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)
    canceled_at: datetime | None = Field(
        default=None, sa_type=UTCDateTime, description="When a cancel of the study was asked."
    )


class Mission(SQLModel, table=True):
    """A mission request and its life: status, progress, attempts and the outcome."""

    __tablename__ = "missions"
    __table_args__ = (
        sa.CheckConstraint(_STATUS_CHECK, name="status"),
        sa.CheckConstraint("attempt >= 0", name="attempt"),
        sa.CheckConstraint("(study_id IS NULL) = (study_index IS NULL)", name="study_index"),
        sa.UniqueConstraint("tenant", "idempotency_key"),
        sa.UniqueConstraint("study_id", "study_index"),
        sa.Index("ix_missions_tenant_created_at_id", "tenant", "created_at", "id"),
        sa.Index("ix_missions_tenant_status_created_at", "tenant", "status", "created_at"),
        sa.Index("ix_missions_status_created_at", "status", "created_at"),
        sa.Index("ix_missions_status_lease_expires_at", "status", "lease_expires_at"),
        # The fair share's pick (app/db/fair_share.py): a tenant's queued missions in claim order.
        sa.Index(
            "ix_missions_queued_tenant_created_at_id",
            "tenant",
            "created_at",
            "id",
            postgresql_where=sa.text("status = 'queued'"),
            sqlite_where=sa.text("status = 'queued'"),
        ),
    )

    id: str = Field(primary_key=True, max_length=36)
    tenant: str = Field(max_length=64, foreign_key="tenants.name")
    name: str = Field(max_length=200)
    status: str = Field(default=MissionStatus.queued.value, max_length=16)
    scenario: dict[str, Any] = Field(sa_type=JSONDocument)
    request_hash: str = Field(max_length=64, description="sha256 of the canonical request body")
    idempotency_key: str | None = Field(
        default=None, max_length=255, description="Unique within the tenant (see __table_args__)."
    )
    profile_name: str | None = Field(
        default=None, max_length=64, index=True, description="Stored profile the mission names."
    )
    profile: dict[str, Any] = Field(
        sa_type=JSONDocument,
        description="The profile as resolved when the mission was accepted (a mix's first entry's).",
    )
    profiles: list[dict[str, Any]] | None = Field(
        default=None,
        sa_type=JSONDocument,
        description="Mixed fleets: every entry's profile as resolved when the mission was accepted.",
    )
    profile_names: list[str] | None = Field(
        default=None, sa_type=JSONDocument, description="Mixed fleets: the stored profiles the entries name."
    )
    parent_id: str | None = Field(
        default=None,
        max_length=36,
        index=True,
        foreign_key="missions.id",
        description="A replan: the mission it continues.",
    )
    replan: dict[str, Any] | None = Field(
        default=None, sa_type=JSONDocument, description="A replan: the field report it plans from."
    )
    study_id: str | None = Field(
        default=None,
        max_length=36,
        foreign_key="studies.id",
        description="A study's point: the study (indexed by the unique (study_id, study_index)).",
    )
    study_index: int | None = Field(default=None, description="A study's point: its place in the grid.")
    curve_fleet_sizes: list[int] | None = Field(
        default=None, sa_type=JSONDocument, description="Plan coverage curves for these fleet sizes too."
    )
    trying_fleet_size: int | None = Field(default=None)
    best_so_far: dict[str, Any] | None = Field(default=None, sa_type=JSONDocument)
    """The search's best plan so far while an attempt runs (BestSoFar as JSON)."""
    attempt: int = Field(default=0)
    error: dict[str, Any] | None = Field(default=None, sa_type=JSONDocument)
    created_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)
    enqueued_at: datetime | None = Field(default=None, sa_type=UTCDateTime)
    started_at: datetime | None = Field(default=None, sa_type=UTCDateTime)
    finished_at: datetime | None = Field(default=None, sa_type=UTCDateTime)
    lease_expires_at: datetime | None = Field(default=None, sa_type=UTCDateTime)
    heartbeat_at: datetime | None = Field(
        default=None, sa_type=UTCDateTime, description="Last lease renewal by the running attempt."
    )
    worker: str | None = Field(
        default=None, max_length=255, description="'<node>:<pid>' of the process running the mission."
    )
    release_requested: bool = Field(
        default=False,
        sa_column_kwargs={"server_default": sa.false()},
        description="The worker is shutting down: give the mission back to the queue.",
    )


class AttemptRow(SQLModel, table=True):
    """One run of a mission by one process: the audit trail of claims, heartbeats and outcomes
    (two runs of one mission never overlap in time, see the fault tests). A run released at a
    shutdown gives its attempt number back, so the next run has the same ``attempt``; a row
    without ``outcome`` is the open run."""

    __tablename__ = "mission_attempts"

    id: int | None = Field(default=None, primary_key=True)
    mission_id: str = Field(
        max_length=36,
        index=True,
        foreign_key="missions.id",
        ondelete="CASCADE",
    )
    attempt: int
    worker: str = Field(max_length=255)
    claimed_at: datetime = Field(sa_type=UTCDateTime)
    heartbeat_at: datetime = Field(sa_type=UTCDateTime)
    finished_at: datetime | None = Field(default=None, sa_type=UTCDateTime)
    outcome: str | None = Field(default=None, max_length=32)


class PlanRow(SQLModel, table=True):
    """The plan of a succeeded mission: summary columns and the full plan document."""

    __tablename__ = "plans"

    mission_id: str = Field(
        primary_key=True,
        max_length=36,
        foreign_key="missions.id",
        ondelete="CASCADE",
    )
    status: str = Field(max_length=16)
    feasible: bool
    fleet_size: int | None
    completion_s: float | None
    explored_fraction: float
    optimal: bool = Field(description="Fleet size minimal and completion time proven optimal.")
    document: dict[str, Any] = Field(sa_type=JSONDocument)
    created_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)


class TrialRow(SQLModel, table=True):
    """One fleet size (or composition) tried by the search (written after each trial, so
    progress is visible); ``seq`` is its place in the search's order."""

    __tablename__ = "trials"
    __table_args__ = (sa.UniqueConstraint("mission_id", "seq"),)

    id: int | None = Field(default=None, primary_key=True)
    mission_id: str = Field(
        max_length=36,
        index=True,
        foreign_key="missions.id",
        ondelete="CASCADE",
    )
    seq: int = Field(description="0-based place of the trial in the search's order.")
    fleet_size: int
    outcome: str = Field(max_length=32)
    completion_s: float | None = None
    solve_time_s: float
    document: dict[str, Any] = Field(sa_type=JSONDocument)


class RenderedDocument(SQLModel, table=True):
    """One document of a succeeded mission's plan (the JSON plan, an export, a figure, the map)
    as the API serves it, in one content coding: rendered once, since a finished plan never
    changes. ``etag`` is a strong validator of these bytes, so that a conditional request is
    answered from this row's small columns without reading ``content``."""

    __tablename__ = "rendered_documents"
    __table_args__ = (sa.CheckConstraint("coding IN ('identity', 'gzip', 'br')", name="coding"),)

    mission_id: str = Field(primary_key=True, max_length=36, foreign_key="missions.id", ondelete="CASCADE")
    name: str = Field(
        primary_key=True,
        max_length=64,
        description="What the URL names: plan, plan.kml, figures/battery.png, map",
    )
    coding: str = Field(primary_key=True, max_length=16, description="Content-Encoding (identity: none).")
    media_type: str = Field(max_length=100)
    filename: str | None = Field(default=None, max_length=100, description="Content-Disposition's name.")
    etag: str = Field(max_length=40, description='The quoted strong entity tag, "<32 hex digits>".')
    size_bytes: int
    content: bytes = Field(sa_type=sa.LargeBinary)
    created_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)


class ExecutionStatus(StrEnum):
    active = "active"
    ended = "ended"


class Execution(SQLModel, table=True):
    """A succeeded plan being carried out in the field: from the deployment time ``started_at``
    (t0), robots report (:class:`ExecutionReport`) and the service compares them with the plan
    it follows, the mission's or an adopted replan's (``plan_mission_id``)."""

    __tablename__ = "executions"
    __table_args__ = (
        sa.CheckConstraint("status IN ('active', 'ended')", name="status"),
        sa.Index("ix_executions_tenant_created_at_id", "tenant", "created_at", "id"),
        # One active execution per mission.
        sa.Index(
            "ix_executions_active_mission",
            "mission_id",
            unique=True,
            postgresql_where=sa.text("status = 'active'"),
            sqlite_where=sa.text("status = 'active'"),
        ),
    )

    id: str = Field(primary_key=True, max_length=36)
    tenant: str = Field(max_length=64, foreign_key="tenants.name")
    mission_id: str = Field(max_length=36, foreign_key="missions.id", description="The mission executed.")
    plan_mission_id: str = Field(
        max_length=36,
        foreign_key="missions.id",
        description="The plan followed now: the mission's own, or an adopted replan's.",
    )
    status: str = Field(default=ExecutionStatus.active.value, max_length=16)
    started_at: datetime = Field(sa_type=UTCDateTime, description="Deployment time t0.")
    time_scale: float = Field(
        default=1.0,
        description="Execution s per wall-clock s: 1 in the field, more in an accelerated exercise.",
    )
    ended_at: datetime | None = Field(default=None, sa_type=UTCDateTime)
    created_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)
    report_count: int = Field(default=0, description="Reports stored (capped by a setting).")
    last_report_at: datetime | None = Field(
        default=None, sa_type=UTCDateTime, description="Last batch stored."
    )
    adopted: list[dict[str, Any]] = Field(
        default_factory=list,
        sa_type=JSONDocument,
        description="The plans followed in turn: {mission_id, adopted_at, t_s}.",
    )


class ExecutionReport(SQLModel, table=True):
    """One robot's field report, tracked on the plan's grid; idempotent by (robot, seq)."""

    __tablename__ = "execution_reports"
    __table_args__ = (
        sa.UniqueConstraint("execution_id", "robot_id", "seq"),
        sa.Index("ix_execution_reports_execution_id_robot_id_t_s", "execution_id", "robot_id", "t_s"),
        sa.Index("ix_execution_reports_execution_id_t_s", "execution_id", "t_s"),
    )

    id: int | None = Field(default=None, primary_key=True)
    execution_id: str = Field(max_length=36, foreign_key="executions.id", ondelete="CASCADE")
    robot_id: int
    seq: int = Field(sa_type=sa.BigInteger)
    t_s: float = Field(description="Seconds since t0.")
    x_m: float
    y_m: float
    col: int = Field(description="The free cell it is tracked at.")
    row: int
    on_obstacle: bool
    battery_j: float
    state: str = Field(max_length=16)
    explored_cells: list[list[int]] | None = Field(default=None, sa_type=JSONDocument)
    errors: list[dict[str, Any]] | None = Field(default=None, sa_type=JSONDocument)
    received_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)


class ExecutionCell(SQLModel, table=True):
    """A free cell reported explored, at the time of its earliest report (the as-run curve)."""

    __tablename__ = "execution_cells"

    execution_id: str = Field(
        primary_key=True, max_length=36, foreign_key="executions.id", ondelete="CASCADE"
    )
    col: int = Field(primary_key=True)
    row: int = Field(primary_key=True)
    first_t_s: float


class ExecutionAlert(SQLModel, table=True):
    """An alert of an execution, raised once per (kind, subject) and acknowledged through the API."""

    __tablename__ = "execution_alerts"
    __table_args__ = (sa.UniqueConstraint("execution_id", "kind", "subject"),)

    id: int | None = Field(default=None, primary_key=True)
    execution_id: str = Field(max_length=36, foreign_key="executions.id", ondelete="CASCADE", index=True)
    kind: str = Field(max_length=32)
    subject: str = Field(max_length=32, description="robot:<id> or mission.")
    robot_id: int | None = None
    t_s: float = Field(description="When it became true, seconds since t0.")
    raised_at: datetime = Field(default_factory=utcnow, sa_type=UTCDateTime)
    reason: str = Field(max_length=500)
    acknowledged_at: datetime | None = Field(default=None, sa_type=UTCDateTime)
    acknowledged_by: str | None = Field(default=None, max_length=64, description="The key's prefix, or open.")


class ExecutionRobot(SQLModel, table=True):
    """Each robot's latest report of an execution (by time, then seq): the execution's state
    now is read from these few rows, not from every report."""

    __tablename__ = "execution_robots"

    execution_id: str = Field(
        primary_key=True, max_length=36, foreign_key="executions.id", ondelete="CASCADE"
    )
    robot_id: int = Field(primary_key=True)
    report_id: int = Field(foreign_key="execution_reports.id", ondelete="CASCADE")
    t_s: float
    seq: int = Field(sa_type=sa.BigInteger)
