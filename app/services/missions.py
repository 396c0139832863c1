"""Mission use cases: accept (validate, store, commit, then send), read, list, cancel, plans."""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import logging
import uuid
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from app.config import Settings
from app.db import repository as repo
from app.db.engine import read_scope, session_scope
from app.db.models import Mission, MissionStatus, PlanRow, utcnow
from app.db.text import unstorable_character
from app.planner import (
    EnergyProfile,
    InvalidScenarioError,
    LimitExceededError,
    MixedFleet,
    Plan,
    Scenario,
    Trial,
    check_replan_work,
    parse_profile,
    parse_replan,
    parse_scenario,
    scenario_work,
    validate_replan,
    validate_scenario,
)
from app.services.errors import (
    BrokerUnavailableError,
    ConflictError,
    IdempotencyKeyReusedError,
    InvalidCursorError,
    NotFoundError,
    NotReadyError,
    QuotaExceededError,
)
from app.services.queue import Dispatcher

log = logging.getLogger(__name__)

ACTIVE_QUOTA_RETRY_AFTER_S = 30
"""Retry-After of a tenant at its active-mission quota: about the time a small mission takes."""


@dataclass(frozen=True)
class MissionRecord:
    """A mission with what the API shows of it."""

    mission: Mission
    trials: list[Trial]
    plan: PlanRow | None = None

    @property
    def status(self) -> MissionStatus:
        return MissionStatus(self.mission.status)


@dataclass(frozen=True)
class Accepted:
    record: MissionRecord
    replayed: bool
    """True when an Idempotency-Key matched an earlier, identical request."""


def request_hash(body: object) -> str:
    """sha256 of the body's canonical JSON (key order and whitespace do not matter)."""
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(canonical.encode()).hexdigest()


def check_service_limits(scenario: Scenario, settings: Settings) -> None:
    """Limits of this service that the planner does not know about. A scenario that leaves
    ``solver.time_limit_s`` unset gets the service's limit (see ``solver_job.capped``); one that
    asks for more than the limit is rejected."""
    asked = scenario.solver.model_fields_set
    if "time_limit_s" in asked and scenario.solver.time_limit_s > settings.solver_time_limit_s:
        raise LimitExceededError.single(
            ("solver", "time_limit_s"),
            f"{scenario.solver.time_limit_s:g} s per trial exceeds this service's limit of "
            f"{settings.solver_time_limit_s:g} s",
        )
    if "threads" in asked and scenario.solver.threads != settings.solver_threads:
        # HiGHS keeps one thread pool per process, so every solve of a worker uses the same count.
        raise LimitExceededError.single(
            ("solver", "threads"),
            f"this service's workers run HiGHS with {settings.solver_threads} thread(s) per solve; "
            f"ask for {settings.solver_threads} or leave solver.threads unset",
        )


def accept_mission(
    engine: Engine,
    dispatcher: Dispatcher,
    settings: Settings,
    tenant: str,
    body: object,
    *,
    idempotency_key: str | None,
) -> Accepted:
    """Validate ``body`` completely, store the tenant's mission, commit, and only then send it.

    Validation (rasterising the area included) runs outside any database transaction; the only
    write transaction is the short insert. Nothing is stored or sent when the body is invalid,
    the broker is down or the tenant already has ``tenant_max_active_missions`` unfinished
    missions. If sending fails the mission stays ``queued`` and a reconciler sends it later.
    """
    scenario = parse_scenario(body, settings.planner_limits)
    check_service_limits(scenario, settings)
    digest = request_hash(body)
    earlier = _replayed(engine, tenant, idempotency_key, digest)
    if earlier is not None:
        return earlier
    require_dispatcher(dispatcher)
    resolved = resolve_profiles(scenario, stored_profiles(engine, tenant), settings)

    def build(session: Session) -> Mission:
        still_stored(session, tenant, resolved)
        return new_mission(
            tenant,
            scenario.name,
            body,  # type: ignore[arg-type]  # parse_scenario accepted it: a dict
            resolved,
            request_hash=digest,
            idempotency_key=idempotency_key,
        )

    return _insert_and_send(engine, dispatcher, settings, tenant, idempotency_key, digest, build)


def new_mission(
    tenant: str,
    name: str,
    scenario: dict[str, Any],
    resolved: ResolvedProfiles,
    *,
    request_hash: str,
    idempotency_key: str | None = None,
    **extra: Any,
) -> Mission:
    """A queued mission of ``scenario`` with its profiles as resolved now (``extra``: the columns
    of a replan or a study's point)."""
    return Mission(
        id=str(uuid.uuid4()),
        tenant=tenant,
        name=name,
        status=MissionStatus.queued.value,
        scenario=scenario,
        request_hash=request_hash,
        idempotency_key=idempotency_key,
        profile_name=resolved.stored[0][1] if resolved.stored and not resolved.mixed else None,
        profile=resolved.profiles[0].model_dump(mode="json"),
        profiles=[p.model_dump(mode="json") for p in resolved.profiles] if resolved.mixed else None,
        profile_names=[name for _, name in resolved.stored] if resolved.mixed else None,
        created_at=utcnow(),
        **extra,
    )


def still_stored(session: Session, tenant: str, resolved: ResolvedProfiles) -> None:
    """The stored profiles a mission names, locked until the insert commits (a delete of one
    waits); one deleted since it was validated is the same answer as if it never existed."""
    for loc, stored_name in resolved.stored:
        if repo.get_profile(session, tenant, stored_name, for_update=True) is None:
            raise InvalidScenarioError.single((*loc, "profile"), f"unknown profile {stored_name!r}")


def accept_replan(
    engine: Engine,
    dispatcher: Dispatcher,
    settings: Settings,
    tenant: str,
    parent_id: str,
    body: object,
    *,
    idempotency_key: str | None,
    request_body: object = None,
) -> Accepted:
    """A replan of the tenant's mission ``parent_id`` from the field report ``body``: validated
    against the parent's plan (every error names the report's field), stored as a new mission
    linked to its parent, committed, then sent. The parent must have succeeded with robots. An
    Idempotency-Key works as for a new mission (the key and the parent with the request, which
    is ``request_body`` when the report was built from it: a replan from an execution)."""
    request = parse_replan(body)
    with read_scope(engine) as session:
        parent = _load(session, tenant, parent_id)
        row = repo.get_plan(session, parent_id) if parent.status == MissionStatus.succeeded.value else None
        if row is None:
            raise InvalidScenarioError.single(
                ("robots",), f"mission {parent_id} is {parent.status}: it has no plan to replan"
            )
        plan_document = row.document
        scenario_doc = parent.scenario
        profile_docs = parent.profiles or [parent.profile]
    # Outside the transaction: the parent plan is counted before it is read (validated).
    scenario = parse_scenario(scenario_doc, settings.planner_limits)
    explored = 0 if request.explored_cells == "as_planned" else len(request.explored_cells)
    check_replan_work(
        scenario_work(scenario, settings.planner_limits),
        _path_points(plan_document),
        explored,
        settings.planner_limits,
    )
    plan = Plan.model_validate(plan_document)
    profiles = [parse_profile(doc) for doc in profile_docs]
    check_service_limits(scenario, settings)
    validate_replan(
        scenario, plan, request, profiles={p.name: p for p in profiles}, limits=settings.planner_limits
    )
    digest = request_hash({"parent": parent_id, "replan": body if request_body is None else request_body})
    earlier = _replayed(engine, tenant, idempotency_key, digest)
    if earlier is not None:
        return earlier
    require_dispatcher(dispatcher)

    def build(session: Session) -> Mission:
        return Mission(
            id=str(uuid.uuid4()),
            tenant=tenant,
            name=f"{parent.name} (replan at {request.elapsed_s:g} s)"[:200],
            status=MissionStatus.queued.value,
            scenario=scenario_doc,
            request_hash=digest,
            idempotency_key=idempotency_key,
            profile_name=parent.profile_name,
            profile=parent.profile,
            profiles=parent.profiles,
            profile_names=parent.profile_names,
            parent_id=parent_id,
            replan=request.model_dump(mode="json"),
            created_at=utcnow(),
        )

    return _insert_and_send(engine, dispatcher, settings, tenant, idempotency_key, digest, build)


def _path_points(plan_document: dict[str, Any]) -> int:
    """Points of every robot's path in a stored plan document, counted without reading it."""
    robots = plan_document.get("robots")
    if not isinstance(robots, list):
        return 0
    return sum(len(r["path"]) for r in robots if isinstance(r, dict) and isinstance(r.get("path"), list))


def _replayed(engine: Engine, tenant: str, idempotency_key: str | None, digest: str) -> Accepted | None:
    """The earlier mission of a request with this Idempotency-Key and the same body, if any."""
    if idempotency_key is None:
        return None
    earlier = _replay(engine, tenant, idempotency_key, digest)
    return None if earlier is None else Accepted(earlier, replayed=True)


def _insert_and_send(
    engine: Engine,
    dispatcher: Dispatcher,
    settings: Settings,
    tenant: str,
    idempotency_key: str | None,
    digest: str,
    build: Callable[[Session], Mission],
) -> Accepted:
    """The one write of a new mission: insert the mission that ``build`` makes (the tenant under
    its quota) in a short transaction holding the tenant's lock, commit, and only then send. If
    sending fails the mission stays ``queued`` and a reconciler sends it later. A concurrent
    request with the same Idempotency-Key that committed first is replayed."""
    try:
        with session_scope(engine) as session:
            repo.lock_tenant(session, tenant)
            mission = build(session)
            _check_active_quota(session, tenant, settings)
            repo.add_mission(session, mission)
    except IntegrityError:
        # A concurrent request of the tenant with the same Idempotency-Key committed first.
        if idempotency_key is None:
            raise
        earlier = _replay(engine, tenant, idempotency_key, digest)
        if earlier is None:
            raise
        return Accepted(earlier, replayed=True)
    send_committed(engine, dispatcher, [mission.id])
    return Accepted(MissionRecord(mission, trials=[]), replayed=False)


def list_replans(engine: Engine, tenant: str, parent_id: str) -> list[MissionRecord]:
    """The replans of the tenant's mission ``parent_id``, oldest first."""
    with read_scope(engine) as session:
        _load(session, tenant, parent_id)
        missions = repo.list_replans(session, tenant, parent_id)
        trials = repo.list_trials_of(session, [m.id for m in missions])
        plans = repo.plan_summaries_of(session, [m.id for m in missions])
        return [
            MissionRecord(m, [Trial.model_validate(t.document) for t in trials[m.id]], plans.get(m.id))
            for m in missions
        ]


def _check_active_quota(session: Session, tenant: str, settings: Settings) -> None:
    """The tenant's unfinished missions are capped; the caller holds the tenant's lock."""
    active = repo.count_active_missions(session, tenant)
    if active >= settings.tenant_max_active_missions:
        raise QuotaExceededError(
            f"tenant {tenant!r} has {active} queued or running missions, this service's limit is "
            f"{settings.tenant_max_active_missions}; wait for one to finish or cancel one",
            retry_after_s=ACTIVE_QUOTA_RETRY_AFTER_S,
        )


def require_dispatcher(dispatcher: Dispatcher) -> None:
    """Refuse a mission (nothing stored) while nothing could run it: the broker is down."""
    try:
        dispatcher.ping()
    except Exception as exc:
        log.warning("refusing a mission: the dispatcher is unavailable (%s)", exc)
        raise BrokerUnavailableError(
            "the task broker cannot be reached right now, so the mission was not accepted (nothing "
            "was stored); try again shortly"
        ) from exc


def send_committed(engine: Engine, dispatcher: Dispatcher, mission_ids: list[str]) -> list[str]:
    """Send committed missions and record when each was sent; the ids sent.

    A mission whose send fails keeps its old ``enqueued_at`` (unset for a new one), so recovery
    sends it at its next round. A send that succeeds but is not recorded is sent again later,
    which is harmless: the claim is a compare-and-set.

    Each mission is recorded in a transaction of its own: a worker may claim one of them
    meanwhile, and one UPDATE of several rows, locking them in its own order, deadlocked with
    such a claim (PostgreSQL "deadlock detected" on a study's points)."""
    sent = []
    for mission_id in mission_ids:
        try:
            dispatcher.send(mission_id)
        except Exception:
            log.exception("mission %s is stored but could not be sent; will retry", mission_id)
            continue
        sent.append(mission_id)
    now = utcnow()
    for mission_id in sent:
        with session_scope(engine) as session:
            repo.mark_enqueued(session, [mission_id], now=now)
    return sent


def _replay(engine: Engine, tenant: str, key: str, digest: str) -> MissionRecord | None:
    with read_scope(engine) as session:
        mission = repo.get_mission_by_idempotency_key(session, tenant, key)
        if mission is None:
            return None
        if mission.request_hash != digest:
            # Say nothing of the earlier mission: the key may be shared by mistake.
            raise IdempotencyKeyReusedError(
                "this Idempotency-Key was first used with a different request body; use a new key "
                "for a new mission"
            )
        return _record(session, mission)


@dataclass(frozen=True)
class ResolvedProfiles:
    profiles: list[EnergyProfile]
    """Each fleet entry's profile as it is now, in the fleet's order."""
    stored: list[tuple[tuple[str | int, ...], str]]
    """(where in the scenario, name) of each entry that names a stored profile."""
    mixed: bool


class StoredProfiles(Mapping[str, EnergyProfile]):
    """The profiles a tenant sees, by name, each parsed when a scenario first names it: a tenant
    with many large stored profiles costs a request only the ones it names."""

    def __init__(self, documents: dict[str, dict[str, Any]]) -> None:
        self._documents = documents
        self._parsed: dict[str, EnergyProfile] = {}

    def __getitem__(self, name: str) -> EnergyProfile:
        if name not in self._parsed:
            self._parsed[name] = parse_profile(self._documents[name])
        return self._parsed[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._documents)

    def __len__(self) -> int:
        return len(self._documents)


def stored_profiles(engine: Engine, tenant: str) -> StoredProfiles:
    """Every profile the tenant sees (the built-in ones and its own), by name."""
    with read_scope(engine) as session:
        return StoredProfiles({row.name: row.document for row in repo.list_profiles(session, tenant)})


def resolve_profiles(
    scenario: Scenario, stored: Mapping[str, EnergyProfile], settings: Settings
) -> ResolvedProfiles:
    """Validate the scenario against the profiles the tenant sees (``stored``), outside any
    transaction; the mission's profiles as they are now (they are stored with the mission, so a
    later change of a profile does not change a queued mission), and the stored profiles it names."""
    validate_scenario(scenario, profiles=stored, limits=settings.planner_limits)
    fleet = scenario.fleet
    entries: list[tuple[tuple[str | int, ...], str | EnergyProfile]]
    if isinstance(fleet, MixedFleet):
        entries = [(("fleet", "mix", i), e.profile) for i, e in enumerate(fleet.mix)]
    else:
        entries = [(("fleet",), fleet.profile)]
    profiles: list[EnergyProfile] = []
    names: list[tuple[tuple[str | int, ...], str]] = []
    for loc, named in entries:
        if isinstance(named, EnergyProfile):
            profiles.append(named)
        else:
            profiles.append(stored[named])
            names.append((loc, named))
    return ResolvedProfiles(profiles, names, isinstance(fleet, MixedFleet))


def _record(session: Session, mission: Mission) -> MissionRecord:
    """What the API shows of a mission: never the plan document (only its summary)."""
    trials = [Trial.model_validate(t.document) for t in repo.list_trials(session, mission.id)]
    return MissionRecord(mission, trials, repo.get_plan_summary(session, mission.id))


def _load(session: Session, tenant: str, mission_id: str) -> Mission:
    """The tenant's mission; another tenant's is as unknown as one that does not exist."""
    mission = repo.get_tenant_mission(session, tenant, mission_id)
    if mission is None:
        raise NotFoundError(f"no mission with id {mission_id!r}")
    return mission


def get_mission(engine: Engine, tenant: str, mission_id: str) -> MissionRecord:
    with read_scope(engine) as session:
        return _record(session, _load(session, tenant, mission_id))


def encode_cursor(created_at: datetime, id_: str) -> str:
    """The cursor of the page after the row (created_at, id) in newest-first order."""
    raw = json.dumps([created_at.isoformat(), id_]).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def decode_cursor(cursor: str) -> repo.PageKey:
    """The position that a cursor of :func:`encode_cursor` names, or :class:`InvalidCursorError`
    saying why ``cursor`` cannot be one: not the base64 JSON ``[time, id]`` of a row, a time
    without a zone, a time with no UTC value in range (``0001-01-01T00:00:00+14:00``), or an id
    that the database cannot store (``app.db.text``)."""
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        created_at, id_ = json.loads(raw)
        if not isinstance(created_at, str) or not isinstance(id_, str):
            raise TypeError("not two strings")
        at = datetime.fromisoformat(created_at)
    except (binascii.Error, ValueError, TypeError):
        raise InvalidCursorError(cursor, "it is not the base64 JSON [time, id] of a listed row") from None
    if at.tzinfo is None:
        raise InvalidCursorError(cursor, f"its time {created_at} has no time zone")
    try:
        utc = at.astimezone(UTC)
    except OverflowError:
        raise InvalidCursorError(cursor, f"its time {created_at} is out of range in UTC") from None
    unstorable = unstorable_character(id_)
    if unstorable is not None:
        raise InvalidCursorError(cursor, f"its id: {unstorable}")
    return repo.PageKey(utc, id_)


def list_mission_rows(
    engine: Engine,
    tenant: str,
    *,
    status: MissionStatus | None,
    limit: int,
    cursor: str | None,
    study_id: str | None = None,
) -> tuple[list[Mission], str | None]:
    """A page of the tenant's missions, newest first, without their trials or plans, and the
    cursor of the next page (None on the last). Study points are listed only with ``study_id``
    (then only that study's)."""
    after = decode_cursor(cursor) if cursor else None
    with read_scope(engine) as session:
        missions = list(
            repo.list_missions(
                session, tenant, status=status, limit=limit + 1, after=after, study_id=study_id
            )
        )
    more = len(missions) > limit
    missions = missions[:limit]
    return missions, encode_cursor(missions[-1].created_at, missions[-1].id) if more else None


def records_of(engine: Engine, missions: list[Mission]) -> list[MissionRecord]:
    """The records of ``missions`` (rows of :func:`list_mission_rows`): their trials and plan
    summaries, in two queries whatever their number."""
    if not missions:
        return []
    ids = [m.id for m in missions]
    with read_scope(engine) as session:
        trials = repo.list_trials_of(session, ids)
        plans = repo.plan_summaries_of(session, ids)
    return [
        MissionRecord(m, [Trial.model_validate(t.document) for t in trials[m.id]], plans.get(m.id))
        for m in missions
    ]


def cancel_mission(engine: Engine, tenant: str, mission_id: str) -> MissionRecord:
    """Queued missions end canceled now; running ones become canceling and stop at the next
    trial; canceling ones stay so. Finished missions cannot be canceled (ConflictError)."""
    with session_scope(engine) as session:
        mission = _load(session, tenant, mission_id)
        if mission.status == MissionStatus.canceling.value:
            return _record(session, mission)
        if not repo.request_cancel(session, mission_id, now=utcnow()):
            mission = _load(session, tenant, mission_id)
            raise ConflictError(f"mission {mission_id} is {mission.status} and cannot be canceled")
        return _record(session, _load(session, tenant, mission_id))


def _require_plan(mission: Mission) -> None:
    """Nothing when the mission succeeded (it has its plan); else the plan's 409."""
    mission_id = mission.id
    status = MissionStatus(mission.status)
    if status is MissionStatus.succeeded:
        return
    if status.finished:
        raise ConflictError(f"mission {mission_id} ended {status.value}; it has no plan")
    raise NotReadyError(f"mission {mission_id} is {status.value}; its plan is not ready yet")


def check_plan_ready(engine: Engine, tenant: str, mission_id: str) -> None:
    """Nothing when the tenant's mission has its plan; else 404 (unknown, or another tenant's),
    409 (it ended without a plan) or 409 with Retry-After (not yet), without loading any document."""
    with read_scope(engine) as session:
        _require_plan(_load(session, tenant, mission_id))
