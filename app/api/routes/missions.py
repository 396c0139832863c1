"""Mission routes: thin wrappers around :mod:`app.services.missions` (the plan's other formats
are in :mod:`.exports`)."""

from __future__ import annotations

import json
from typing import Annotated, cast

import anyio.to_thread
from fastapi import APIRouter, Header, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from app.api.body import read_json_body
from app.api.cache import FinishedDocuments
from app.api.deps import DispatcherDep, EngineDep, Operator, SettingsDep, ValidationGateDep, Viewer
from app.api.documents import stored_documents
from app.api.errors import PROBLEM_RESPONSES
from app.api.examples import SCENARIO_EXAMPLES
from app.api.schemas import MissionPage, MissionPublic
from app.db.models import MissionStatus
from app.services import executions
from app.services import missions as service
from app.services.documents import PLAN

router = APIRouter(prefix="/missions", tags=["missions"], responses=PROBLEM_RESPONSES)


def _mission_headers(mission: MissionPublic, settings: SettingsDep) -> dict[str, str]:
    headers = {"Location": mission.links.self}
    if not mission.status.finished:
        headers["Retry-After"] = str(settings.retry_after_s)
    return headers


IdempotencyKey = Annotated[
    str | None,
    Header(
        min_length=1,
        max_length=255,
        pattern=r"\S",
        description=(
            "Retry-safe POST: the same key and body return the original mission. Keys are the "
            "tenant's own; an empty or blank key is refused."
        ),
    ),
]


def _accepted(accepted: service.Accepted, response: Response, settings: SettingsDep) -> MissionPublic:
    """A new (or replayed) mission's 202: its status document, Location and Retry-After."""
    mission = MissionPublic.of(accepted.record)
    response.headers.update(_mission_headers(mission, settings))
    if accepted.replayed:
        response.headers["Idempotent-Replayed"] = "true"
    return mission


@router.post(
    "",
    status_code=202,
    summary="Accept a mission: validate, store, queue",
    response_description="The mission was stored and queued (or an identical request replayed).",
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/json": {
                    "schema": {"$ref": "#/components/schemas/Scenario"},
                    "examples": SCENARIO_EXAMPLES,
                }
            },
        }
    },
)
async def create_mission(
    request: Request,
    response: Response,
    engine: EngineDep,
    dispatcher: DispatcherDep,
    settings: SettingsDep,
    principal: Operator,
    gate: ValidationGateDep,
    idempotency_key: IdempotencyKey = None,
) -> MissionPublic:
    body = await read_json_body(request, settings)
    accepted = await gate.run(
        service.accept_mission,
        engine,
        dispatcher,
        settings,
        principal.tenant,
        body,
        idempotency_key=idempotency_key,
    )
    return _accepted(accepted, response, settings)


@router.post(
    "/{mission_id}/replans",
    status_code=202,
    summary="Replan a mission from the field: robots' positions, batteries, losses, or an execution",
    response_description="The replan was stored as a new mission linked to its parent, and queued.",
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ReplanRequest"}}},
        }
    },
)
async def create_replan(
    mission_id: str,
    request: Request,
    response: Response,
    engine: EngineDep,
    dispatcher: DispatcherDep,
    settings: SettingsDep,
    principal: Operator,
    gate: ValidationGateDep,
    idempotency_key: IdempotencyKey = None,
) -> MissionPublic:
    body = await read_json_body(request, settings)
    accept = executions.accept_field_replan if executions.is_field_replan(body) else service.accept_replan
    accepted = await gate.run(
        accept,
        engine,
        dispatcher,
        settings,
        principal.tenant,
        mission_id,
        body,
        idempotency_key=idempotency_key,
    )
    return _accepted(accepted, response, settings)


@router.get("/{mission_id}/replans", summary="A mission's replans, oldest first")
def list_replans(mission_id: str, engine: EngineDep, principal: Viewer) -> list[MissionPublic]:
    return [MissionPublic.of(r) for r in service.list_replans(engine, principal.tenant, mission_id)]


@router.get(
    "",
    summary="Missions, newest first (a study's points only with ?study_id=)",
    response_model=MissionPage,
)
async def list_missions(
    request: Request,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
    status: MissionStatus | None = None,
    limit: Annotated[int | None, Query(ge=1)] = None,
    cursor: Annotated[str | None, Query(max_length=500)] = None,
    study_id: Annotated[
        str | None,
        Query(
            max_length=36, description="List this study's points (without it, study points are not listed)."
        ),
    ] = None,
) -> Response:
    """Each item is the mission's status document (as ``GET /missions/{id}`` sends it): a
    finished mission's comes from the same per-process cache, so a page of finished missions
    costs one query of its rows and no rendering; only the others' trials are read."""
    size = min(limit or settings.page_size, settings.max_page_size)
    cache = cast(FinishedDocuments, request.app.state.status_cache)

    def page() -> bytes:
        missions, next_cursor = service.list_mission_rows(
            engine, principal.tenant, status=status, limit=size, cursor=cursor, study_id=study_id
        )
        documents = {m.id: cache.get(principal.tenant, m.id) for m in missions}
        for record in service.records_of(engine, [m for m in missions if documents[m.id] is None]):
            documents[record.mission.id] = _status_document(cache, principal.tenant, record)
        items = b",".join(documents[m.id] or b"" for m in missions)
        return b'{"items":[' + items + b'],"next_cursor":' + json.dumps(next_cursor).encode() + b"}"

    limiter = cast(anyio.CapacityLimiter, request.app.state.page_threads)
    return Response(await anyio.to_thread.run_sync(page, limiter=limiter), media_type="application/json")


def _status_document(cache: FinishedDocuments, tenant: str, record: service.MissionRecord) -> bytes:
    """A mission's status document; a finished mission's is kept (it never changes)."""
    mission = MissionPublic.of(record)
    document = mission.model_dump_json().encode()
    if mission.status.finished:
        cache.put(tenant, record.mission.id, document)
    return document


@router.get(
    "/{mission_id}",
    summary="A mission: status, progress, timestamps, links",
    response_model=MissionPublic,
)
async def get_mission(
    mission_id: str, request: Request, engine: EngineDep, settings: SettingsDep, principal: Viewer
) -> Response:
    """A finished mission's document never changes: it is rendered once per process and then
    served from memory, so polling it costs no query and no rendering."""
    cache = cast(FinishedDocuments, request.app.state.status_cache)
    document = cache.get(principal.tenant, mission_id)
    headers: dict[str, str] = {}
    if document is None:
        record = await run_in_threadpool(service.get_mission, engine, principal.tenant, mission_id)
        document = _status_document(cache, principal.tenant, record)
        if not record.status.finished:
            headers["Retry-After"] = str(settings.retry_after_s)
    return Response(document, media_type="application/json", headers=headers)


@router.post(
    "/{mission_id}/cancel",
    status_code=202,
    summary="Cancel: a queued mission ends now, a running one at its next trial",
)
def cancel_mission(
    mission_id: str, response: Response, engine: EngineDep, settings: SettingsDep, principal: Operator
) -> MissionPublic:
    mission = MissionPublic.of(service.cancel_mission(engine, principal.tenant, mission_id))
    response.headers.update(_mission_headers(mission, settings))
    return mission


@router.get(
    "/{mission_id}/plan",
    summary="The plan document (409 with Retry-After while it is not ready)",
    response_model=None,
    responses={200: {"description": "The planner's Plan", "content": {"application/json": {}}}},
)
async def get_plan(mission_id: str, request: Request, engine: EngineDep, principal: Viewer) -> Response:
    """Stored bytes, rendered once (:mod:`app.api.documents`)."""
    tenant = principal.tenant
    return await stored_documents(request).serve(
        request,
        tenant,
        mission_id,
        PLAN,
        lambda: service.check_plan_ready(engine, tenant, mission_id),
    )
