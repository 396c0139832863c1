"""The map of a mission's plan (the dashboard draws it): laid out once per frame, at its first
request, and then served as stored bytes (:mod:`app.api.documents`)."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from app.api.deps import EngineDep, Viewer
from app.api.documents import stored_documents
from app.api.errors import PROBLEM_RESPONSES
from app.planner.output.site_map import MapFrame, PlanMap
from app.services.documents import map_document
from app.services.missions import check_plan_ready

router = APIRouter(prefix="/missions", tags=["missions"], responses=PROBLEM_RESPONSES)


@router.get(
    "/{mission_id}/map",
    response_model=PlanMap,
    summary="The plan laid out for a map: area, obstacles, cells by first explored instant, robots",
    description=(
        "frame=local: metres of the local frame (origin at the area's south-west corner); "
        "frame=lonlat: WGS84 [lon, lat], for a georeferenced scenario (409 otherwise), with the "
        "grid's corner lattice. 409 with Retry-After while the plan is not ready, as /plan."
    ),
)
async def get_map(
    mission_id: str,
    request: Request,
    engine: EngineDep,
    principal: Viewer,
    frame: MapFrame = "local",
) -> Response:
    tenant = principal.tenant
    return await stored_documents(request).serve(
        request,
        tenant,
        mission_id,
        map_document(frame),
        lambda: check_plan_ready(engine, tenant, mission_id),
    )
