"""Study routes: thin wrappers around :mod:`app.services.studies`.

Each figure format is a route of its own, so that the OpenAPI document gives each one media type
and content negotiation (406) holds per URL. A figure is rendered in the thread pool; its strong
ETag and 304 come from the HTTP middleware, as on every read (:mod:`app.api.images`).
"""

from __future__ import annotations

from typing import Annotated, cast

from fastapi import APIRouter, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from app.api.body import read_json_body
from app.api.cache import FinishedDocuments
from app.api.deps import DispatcherDep, EngineDep, Operator, SettingsDep, ValidationGateDep, Viewer
from app.api.errors import PROBLEM_RESPONSES
from app.api.images import image, image_responses
from app.api.routes.missions import IdempotencyKey
from app.api.schemas import StudyPage, StudyPublic, StudySummaryPublic
from app.services import studies as service

router = APIRouter(prefix="/studies", tags=["studies"], responses=PROBLEM_RESPONSES)

FIGURE_CACHE_ENTRIES = 64
_figures = FinishedDocuments(FIGURE_CACHE_ENTRIES)
"""Rendered figures of finished studies (only finished studies have figures), by tenant and
study/name.format: drawing one takes up to a second of CPU, serving it again a lookup."""
FIGURES_DESCRIPTION = (
    "fleet_size-<key>: the fleet size at each value of a varied key, one line per profile and per "
    "combination of the other keys (hollow: not proven minimal; x: infeasible). curves: explored % "
    "by epoch at each point for each fleet size of the study's curves (solid: the plan found; "
    "dashed: the proven upper bound where it is higher). Drawn once every point has finished "
    "(409 with Retry-After before); the study's document lists its figures."
)


def _cache_key(study_id: str) -> str:
    return f"study:{study_id}"


def _study_headers(study: StudyPublic | StudySummaryPublic, settings: SettingsDep) -> dict[str, str]:
    headers = {"Location": study.links.self}
    if study.finished_at is None:
        headers["Retry-After"] = str(settings.retry_after_s)
    return headers


@router.post(
    "",
    status_code=202,
    summary="Accept a study: validate every point, store the study and its point missions, queue them",
    response_description="The study and its points were stored and queued (or an identical request replayed)",
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": {"$ref": "#/components/schemas/StudyRequest"}}},
        }
    },
)
async def create_study(
    request: Request,
    response: Response,
    engine: EngineDep,
    dispatcher: DispatcherDep,
    settings: SettingsDep,
    principal: Operator,
    gate: ValidationGateDep,
    idempotency_key: IdempotencyKey = None,
) -> StudyPublic:
    body = await read_json_body(request, settings)
    accepted = await gate.run(
        service.accept_study,
        engine,
        dispatcher,
        settings,
        principal.tenant,
        body,
        idempotency_key=idempotency_key,
    )
    study = StudyPublic.of_record(accepted.record)
    response.headers.update(_study_headers(study, settings))
    if accepted.replayed:
        response.headers["Idempotent-Replayed"] = "true"
    return study


@router.get("", summary="Studies, newest first")
def list_studies(
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
    limit: Annotated[int | None, Query(ge=1)] = None,
    cursor: Annotated[str | None, Query(max_length=500)] = None,
) -> StudyPage:
    size = min(limit or settings.page_size, settings.max_page_size)
    page = service.list_studies(engine, principal.tenant, limit=size, cursor=cursor)
    return StudyPage(items=[StudySummaryPublic.of(s) for s in page.items], next_cursor=page.next_cursor)


@router.get(
    "/{study_id}",
    summary="A study: status and progress from its points, the table of points, links",
    response_model=StudyPublic,
)
async def get_study(
    study_id: str, request: Request, engine: EngineDep, settings: SettingsDep, principal: Viewer
) -> Response:
    """A finished study's document never changes: it is rendered once per process and then
    served from memory."""
    cache = cast(FinishedDocuments, request.app.state.status_cache)
    document = cache.get(principal.tenant, _cache_key(study_id))
    headers: dict[str, str] = {}
    if document is None:
        record = await run_in_threadpool(service.get_study, engine, principal.tenant, study_id)
        study = StudyPublic.of_record(record)
        document = study.model_dump_json().encode()
        if study.finished_at is not None:
            cache.put(principal.tenant, _cache_key(study_id), document)
        else:
            headers["Retry-After"] = str(settings.retry_after_s)
    return Response(document, media_type="application/json", headers=headers)


@router.post(
    "/{study_id}/cancel",
    status_code=202,
    summary="Cancel a study: its queued points end now, its running ones at their next check",
)
def cancel_study(
    study_id: str, response: Response, engine: EngineDep, settings: SettingsDep, principal: Operator
) -> StudyPublic:
    study = StudyPublic.of_record(service.cancel_study(engine, principal.tenant, study_id))
    response.headers.update(_study_headers(study, settings))
    return study


def _figure(
    engine: EngineDep,
    settings: SettingsDep,
    tenant: str,
    study_id: str,
    name: str,
    fmt: str,
) -> Response:
    key = f"{study_id}/{name}.{fmt}"
    content = _figures.get(tenant, key)
    if content is None:
        content = service.figure(engine, tenant, study_id, name, fmt).content
        _figures.put(tenant, key, content)
    return image(content, fmt)


@router.get(
    "/{study_id}/figures/{name}.svg",
    summary="A figure of the study as SVG (409 with Retry-After while points are unfinished)",
    description=FIGURES_DESCRIPTION,
    response_class=Response,
    responses=image_responses("svg"),
)
def get_figure_svg(
    study_id: str, name: str, engine: EngineDep, settings: SettingsDep, principal: Viewer
) -> Response:
    return _figure(engine, settings, principal.tenant, study_id, name, "svg")


@router.get(
    "/{study_id}/figures/{name}.png",
    summary="A figure of the study as PNG (409 with Retry-After while points are unfinished)",
    description=FIGURES_DESCRIPTION,
    response_class=Response,
    responses=image_responses("png"),
)
def get_figure_png(
    study_id: str, name: str, engine: EngineDep, settings: SettingsDep, principal: Viewer
) -> Response:
    return _figure(engine, settings, principal.tenant, study_id, name, "png")


@router.get("/{study_id}/figures/{filename}", include_in_schema=False)
def get_other_figure(
    study_id: str,
    filename: str,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
) -> Response:
    """Any other file under figures/: a 404 naming the study's figures."""
    return _figure(engine, settings, principal.tenant, study_id, filename, "")
