"""Study use cases: accept (validate every point, store the study and its point missions in one
transaction, commit, then send every point), read (status, progress and the table, derived from
the points), list, cancel, and draw the figures.

A study's point is an ordinary mission (``missions.study_id``): the runner, leases, reconciler,
embedded pool and cancel all apply to it. Points do not count against the tenant's active
missions; the tenant's studies with unfinished points are capped instead
(``tenant_max_active_studies``).
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any, cast

from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from app.config import Settings
from app.db import repository as repo
from app.db.engine import read_scope, session_scope
from app.db.models import Mission, MissionStatus, Study, utcnow
from app.planner import (
    CoverageCurve,
    FieldIssue,
    InvalidStudyError,
    PointError,
    PointOutcome,
    PointPlan,
    PointStatus,
    StudyPoint,
    StudyProgress,
    StudyRequest,
    StudyStatus,
    StudyTable,
    check_points,
    expand_study,
    figure_names_of,
    locate_issues,
    parse_study,
    study_curve,
    study_progress,
    study_status,
    study_table,
)
from app.planner import Study as StudyGrid
from app.services.errors import (
    ConflictError,
    IdempotencyKeyReusedError,
    NotFoundError,
    NotReadyError,
    QuotaExceededError,
)
from app.services.missions import (
    ACTIVE_QUOTA_RETRY_AFTER_S,
    ResolvedProfiles,
    check_service_limits,
    decode_cursor,
    encode_cursor,
    new_mission,
    request_hash,
    require_dispatcher,
    resolve_profiles,
    send_committed,
    stored_profiles,
)
from app.services.queue import Dispatcher

log = logging.getLogger(__name__)

PLAN_FIELDS = (
    "status",
    "feasible",
    "fleet_size",
    "fleet_size_proven_minimal",
    "fleet_size_lower_bound",
    "exploration_rate",
    "completion_s",
    "explored_fraction",
    "time_limit_reached",
)
"""The fields of a point's plan its row shows (read from the plan document in the database)."""


@dataclass(frozen=True)
class StudyRecord:
    """A study with its points (missions in grid order) and its table."""

    study: Study
    points: list[Mission]
    table: StudyTable

    @property
    def finished(self) -> bool:
        return self.table.progress.finished == self.table.progress.total

    @property
    def finished_at(self) -> datetime | None:
        if not self.finished:
            return None
        return max((m.finished_at for m in self.points if m.finished_at is not None), default=None)


@dataclass(frozen=True)
class AcceptedStudy:
    record: StudyRecord
    replayed: bool


def accept_study(
    engine: Engine,
    dispatcher: Dispatcher,
    settings: Settings,
    tenant: str,
    body: object,
    *,
    idempotency_key: str | None,
) -> AcceptedStudy:
    """Validate ``body`` completely (the request, then every point as ``accept_mission``
    validates a mission: the planner's checks, this service's limits, the tenant's profiles),
    outside any transaction; then one transaction inserts the study and every point's mission,
    and only after the commit is each point sent. Nothing is stored or sent when anything is
    invalid, the broker is down or the tenant already has ``tenant_max_active_studies``."""
    study = parse_study(body, settings.planner_limits)
    resolved = _resolve_points(engine, settings, tenant, study)
    # The keys' order orders the points, and canonical JSON sorts keys: hash the order too.
    digest = request_hash({"study": body, "parameters": list(study.request.vary)})
    if idempotency_key is not None:
        earlier = _replay(engine, tenant, idempotency_key, digest)
        if earlier is not None:
            return AcceptedStudy(earlier, replayed=True)
    require_dispatcher(dispatcher)
    row = Study(
        id=str(uuid.uuid4()),
        tenant=tenant,
        name=study.name,
        request=study.request.model_dump(mode="json"),
        parameters=list(study.request.vary),
        request_hash=digest,
        idempotency_key=idempotency_key,
        created_at=utcnow(),
    )
    missions = _point_missions(tenant, study, resolved, row.id)
    try:
        with session_scope(engine) as session:
            repo.lock_tenant(session, tenant)
            _still_stored(session, tenant, study, resolved)
            _check_active_studies(session, tenant, settings)
            repo.add_study(session, row, missions)
    except IntegrityError:
        # A concurrent request of the tenant with the same Idempotency-Key committed first.
        if idempotency_key is None:
            raise
        earlier = _replay(engine, tenant, idempotency_key, digest)
        if earlier is None:
            raise
        return AcceptedStudy(earlier, replayed=True)
    send_committed(engine, dispatcher, [m.id for m in missions])
    return AcceptedStudy(get_study(engine, tenant, row.id), replayed=False)


def _resolve_points(
    engine: Engine, settings: Settings, tenant: str, study: StudyGrid
) -> list[ResolvedProfiles]:
    """Every point validated as ``accept_mission`` validates a mission (this service's limits,
    the profiles the tenant sees), each problem located in the study request, stopping after the
    first few failing points (``check_points``); each point's profiles as they are now."""
    stored = stored_profiles(engine, tenant)

    def resolve(point: StudyPoint) -> ResolvedProfiles:
        scenario = study.scenario(point)
        check_service_limits(scenario, settings)
        return resolve_profiles(scenario, stored, settings)

    return check_points(study, resolve)


def _point_missions(
    tenant: str, study: StudyGrid, resolved: list[ResolvedProfiles], study_id: str
) -> list[Mission]:
    """A queued mission per point: its scenario, its profiles as resolved, its place in the grid."""
    missions = []
    for point, profiles in zip(study.points, resolved, strict=True):
        document = study.document(point)
        missions.append(
            new_mission(
                tenant,
                f"{study.name} #{point.index}"[:200],
                document,
                profiles,
                request_hash=request_hash(document),
                study_id=study_id,
                study_index=point.index,
                curve_fleet_sizes=study.curve_fleet_sizes,
            )
        )
    return missions


def _still_stored(session: Session, tenant: str, study: StudyGrid, resolved: list[ResolvedProfiles]) -> None:
    """The stored profiles the points name, each locked once until the insert commits; a point
    naming one deleted since it was validated is located as any invalid point is."""
    missing: dict[str, bool] = {}
    failures: dict[int, Sequence[FieldIssue]] = {}
    for point, profiles in zip(study.points, resolved, strict=True):
        for loc, name in profiles.stored:
            if name not in missing:
                missing[name] = repo.get_profile(session, tenant, name, for_update=True) is None
            if missing[name]:
                failures[point.index] = [FieldIssue((*loc, "profile"), f"unknown profile {name!r}")]
    if failures:
        raise InvalidStudyError(locate_issues(study, failures))


def _check_active_studies(session: Session, tenant: str, settings: Settings) -> None:
    active = repo.count_active_studies(session, tenant)
    if active >= settings.tenant_max_active_studies:
        raise QuotaExceededError(
            f"tenant {tenant!r} has {active} studies with unfinished points, this service's limit is "
            f"{settings.tenant_max_active_studies}; wait for one to finish or cancel one",
            retry_after_s=ACTIVE_QUOTA_RETRY_AFTER_S,
        )


def _replay(engine: Engine, tenant: str, key: str, digest: str) -> StudyRecord | None:
    with read_scope(engine) as session:
        study = repo.get_study_by_idempotency_key(session, tenant, key)
        if study is None:
            return None
        if study.request_hash != digest:
            raise IdempotencyKeyReusedError(
                "this Idempotency-Key was first used with a different request body; use a new key "
                "for a new study"
            )
        return _record(session, study)


# --- reading ----------------------------------------------------------------------------------


def _outcome(mission: Mission, plan: dict[str, Any] | None) -> PointOutcome:
    status = MissionStatus(mission.status)
    if status is MissionStatus.succeeded and plan is not None:
        curves = plan.get("curves")
        return PointOutcome(
            "succeeded",
            PointPlan(
                **{field: plan[field] for field in PLAN_FIELDS},
                curves=[study_curve(CoverageCurve.model_validate(c)) for c in curves]
                if isinstance(curves, list)
                else None,
            ),
        )
    if status is MissionStatus.failed:
        error = mission.error or {}
        return PointOutcome(
            "failed", error=PointError(title=str(error.get("title", "")), detail=str(error.get("detail", "")))
        )
    return PointOutcome(cast(PointStatus, status.value))


def stored_request(study: Study) -> StudyRequest:
    """The study's request as accepted, its keys of vary in their order."""
    vary = study.request["vary"]
    return StudyRequest.model_validate(
        {**study.request, "vary": {key: vary[key] for key in study.parameters}}
    )


def _record(session: Session, study: Study) -> StudyRecord:
    """The study's table from its points: their statuses, and the fields of their plans the
    table shows (curves too when the study asks for them), never whole plans."""
    request = stored_request(study)
    grid = expand_study(request)
    points = list(repo.study_points(session, study.id))
    done = [m.id for m in points if m.status == MissionStatus.succeeded.value]
    fields = (*PLAN_FIELDS, "curves") if request.curves is not None else PLAN_FIELDS
    plans = repo.plan_fields_of(session, done, fields)
    outcomes = [_outcome(m, plans.get(m.id)) for m in points]
    table = study_table(grid, outcomes, canceled=study.canceled_at is not None)
    return StudyRecord(study, points, table)


def _load(session: Session, tenant: str, study_id: str) -> Study:
    """The tenant's study; another tenant's is as unknown as one that does not exist."""
    study = repo.get_tenant_study(session, tenant, study_id)
    if study is None:
        raise NotFoundError(f"no study with id {study_id!r}")
    return study


def get_study(engine: Engine, tenant: str, study_id: str) -> StudyRecord:
    with read_scope(engine) as session:
        return _record(session, _load(session, tenant, study_id))


@dataclass(frozen=True)
class StudySummary:
    """A study as listed: its row and how its points stand (no table)."""

    study: Study
    status: StudyStatus
    progress: StudyProgress
    finished_at: datetime | None
    figures: list[str]


@dataclass(frozen=True)
class StudyPage:
    items: list[StudySummary]
    next_cursor: str | None


def list_studies(engine: Engine, tenant: str, *, limit: int, cursor: str | None) -> StudyPage:
    """The tenant's studies, newest first (``next_cursor`` None on the last page); each with its
    points counted per status in one query, without any plan or study request."""
    after = decode_cursor(cursor) if cursor else None
    with read_scope(engine) as session:
        studies = list(repo.list_studies(session, tenant, limit=limit + 1, after=after))
        more = len(studies) > limit
        studies = studies[:limit]
        counts = repo.point_counts_of(session, [s.id for s in studies])
        curved = repo.studies_asking_curves(session, [s.id for s in studies])
    items = []
    for study in studies:
        of = counts.get(study.id)
        progress = study_progress(of.by_status if of else {})
        status = study_status(progress, canceled=study.canceled_at is not None)
        finished_at = of.last_finished_at if of and progress.finished == progress.total else None
        figures = figure_names_of(study.parameters, curves=study.id in curved)
        items.append(StudySummary(study, status, progress, finished_at, figures))
    last = studies[-1] if more else None
    return StudyPage(items, encode_cursor(last.created_at, last.id) if last is not None else None)


def cancel_study(engine: Engine, tenant: str, study_id: str) -> StudyRecord:
    """Every point not finished stops: queued ones end canceled now, running ones at their next
    check (canceling). A study already canceled is answered as it is; one whose points have all
    finished cannot be canceled (ConflictError)."""
    with session_scope(engine) as session:
        study = _load(session, tenant, study_id)
        if study.canceled_at is None:
            counts = repo.point_counts_of(session, [study.id]).get(study.id)
            progress = study_progress(counts.by_status if counts else {})
            if progress.finished == progress.total:
                raise ConflictError(f"study {study_id} has finished and cannot be canceled")
            repo.cancel_study(session, study, now=utcnow())
        return _record(session, _load(session, tenant, study_id))


@dataclass(frozen=True)
class RenderedFigure:
    content: bytes
    media_type: str


def figure(engine: Engine, tenant: str, study_id: str, name: str, fmt: str) -> RenderedFigure:
    """The study's figure ``name`` as ``fmt`` ("svg" or "png"). Figures are drawn once every
    point has finished (then they never change): before, 409 with Retry-After."""
    record = get_study(engine, tenant, study_id)
    if name not in record.table.figures:
        raise NotFoundError(
            f"study {study_id} has no figure {name!r}; its figures are {', '.join(record.table.figures)}"
        )
    if not record.finished:
        progress = record.table.progress
        raise NotReadyError(
            f"study {study_id} has {progress.total - progress.finished} of {progress.total} points "
            "unfinished; its figures are drawn once every point has finished"
        )
    # matplotlib is imported by the first figure drawn, not by every process that serves the API.
    from app.planner.output.study_figures import FIGURE_FORMATS, render, study_figure

    return RenderedFigure(render(study_figure(record.table, name), fmt), FIGURE_FORMATS[fmt])
