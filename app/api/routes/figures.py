"""Figure routes: a mission's plan drawn as SVG or PNG, thin wrappers around
:mod:`app.services.figures`.

Each format is a route of its own, so that the OpenAPI document gives each one media type and
content negotiation (406) holds per URL. Any other file under ``figures/`` is a 404 that names
the figures there are. A figure is drawn once, at its first request, and then served as stored
bytes with its stored ETag (:mod:`app.api.documents`).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Request, Response

from app.api.deps import EngineDep, Viewer
from app.api.documents import stored_documents
from app.api.errors import PROBLEM_RESPONSES
from app.api.images import IMMUTABLE, image_responses
from app.planner.output.figures import FIGURE_NAMES
from app.services import figures as service
from app.services.documents import figure_document
from app.services.missions import check_plan_ready

router = APIRouter(prefix="/missions", tags=["missions"], responses=PROBLEM_RESPONSES)

DESCRIPTION = (
    "explored: explored % of the free cells at each instant, with ERR, TRT and the completion "
    "marked; battery: each robot's battery [kJ] over time, with each profile's capacity. Times "
    "are seconds since deployment."
)

FigureName = Annotated[str, Path(description="The figure.", json_schema_extra={"enum": list(FIGURE_NAMES)})]


async def _figure(
    request: Request, engine: EngineDep, tenant: str, mission_id: str, filename: str
) -> Response:
    service.figure_media_type(filename)  # an unknown figure is a 404 before anything is looked up
    return await stored_documents(request).serve(
        request,
        tenant,
        mission_id,
        figure_document(filename),
        lambda: check_plan_ready(engine, tenant, mission_id),
        **{"Cache-Control": IMMUTABLE},
    )


@router.get(
    "/{mission_id}/figures/{name}.svg",
    summary="A figure of the plan as SVG (409 with Retry-After while the plan is not ready)",
    description=DESCRIPTION,
    response_class=Response,
    responses=image_responses("svg"),
)
async def get_figure_svg(
    mission_id: str,
    request: Request,
    name: FigureName,
    engine: EngineDep,
    principal: Viewer,
) -> Response:
    return await _figure(request, engine, principal.tenant, mission_id, f"{name}.svg")


@router.get(
    "/{mission_id}/figures/{name}.png",
    summary="A figure of the plan as PNG (409 with Retry-After while the plan is not ready)",
    description=DESCRIPTION,
    response_class=Response,
    responses=image_responses("png"),
)
async def get_figure_png(
    mission_id: str,
    request: Request,
    name: FigureName,
    engine: EngineDep,
    principal: Viewer,
) -> Response:
    return await _figure(request, engine, principal.tenant, mission_id, f"{name}.png")


@router.get("/{mission_id}/figures/{filename}", include_in_schema=False)
async def get_other_figure(
    mission_id: str,
    request: Request,
    filename: str,
    engine: EngineDep,
    principal: Viewer,
) -> Response:
    """Any other file under figures/: a 404 naming the figures there are."""
    return await _figure(request, engine, principal.tenant, mission_id, filename)
