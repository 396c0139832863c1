"""Figure routes: a mission's plan drawn as SVG or PNG, thin wrappers around
:mod:`app.services.figures`.

Each format is a route of its own, so that the OpenAPI document gives each one media type and
content negotiation (406) holds per URL. Any other file under ``figures/`` is a 404 that names
the figures there are. A figure is rendered in the thread pool (these are sync routes); its
strong ETag comes from its bytes, so ``If-None-Match`` gives a 304 as on the JSON reads.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Request, Response

from app.api.deps import EngineDep, SettingsDep, Viewer
from app.api.errors import PROBLEM_RESPONSES
from app.api.http import entity_tag, none_match
from app.planner.output.figures import FIGURE_FORMATS, FIGURE_NAMES
from app.services import figures as service

router = APIRouter(prefix="/missions", tags=["missions"], responses=PROBLEM_RESPONSES)

CACHE_CONTROL = "private, max-age=86400, immutable"
"""A finished plan never changes, so neither do its figures (kept a day, across releases)."""
DESCRIPTION = (
    "explored: explored % of the free cells at each instant, with ERR, TRT and the completion "
    "marked; battery: each robot's battery [kJ] over time, with each profile's capacity. Times "
    "are seconds since deployment."
)

FigureName = Annotated[str, Path(description="The figure.", json_schema_extra={"enum": list(FIGURE_NAMES)})]


def _figure(
    request: Request, engine: EngineDep, settings: SettingsDep, tenant: str, mission_id: str, filename: str
) -> Response:
    figure = service.get_plan_figure(engine, tenant, mission_id, filename, settings)
    etag = entity_tag(figure.media_type, figure.content)
    headers = {"ETag": etag, "Cache-Control": CACHE_CONTROL}
    if_none_match = request.headers.get("if-none-match")
    if if_none_match is not None and none_match(if_none_match, etag):
        return Response(status_code=304, headers=headers)
    return Response(figure.content, media_type=figure.media_type, headers=headers)


def _responses(fmt: str, schema: dict[str, str]) -> dict[int | str, dict[str, object]]:
    return {
        200: {
            "description": f"The figure as {fmt.upper()}",
            "content": {FIGURE_FORMATS[fmt]: {"schema": schema}},
        }
    }


@router.get(
    "/{mission_id}/figures/{name}.svg",
    summary="A figure of the plan as SVG (409 with Retry-After while the plan is not ready)",
    description=DESCRIPTION,
    response_class=Response,
    responses=_responses("svg", {"type": "string"}),
)
def get_figure_svg(
    mission_id: str,
    name: FigureName,
    request: Request,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
) -> Response:
    return _figure(request, engine, settings, principal.tenant, mission_id, f"{name}.svg")


@router.get(
    "/{mission_id}/figures/{name}.png",
    summary="A figure of the plan as PNG (409 with Retry-After while the plan is not ready)",
    description=DESCRIPTION,
    response_class=Response,
    responses=_responses("png", {"type": "string", "format": "binary"}),
)
def get_figure_png(
    mission_id: str,
    name: FigureName,
    request: Request,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
) -> Response:
    return _figure(request, engine, settings, principal.tenant, mission_id, f"{name}.png")


@router.get("/{mission_id}/figures/{filename}", include_in_schema=False)
def get_other_figure(
    mission_id: str,
    filename: str,
    request: Request,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
) -> Response:
    """Any other file under figures/: a 404 naming the figures there are."""
    return _figure(request, engine, settings, principal.tenant, mission_id, filename)
