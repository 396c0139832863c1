"""The map of a mission's plan (the dashboard draws it): thin wrapper around
:mod:`app.services.plan_map`."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from app.api.deps import EngineDep, SettingsDep, Viewer
from app.api.errors import PROBLEM_RESPONSES
from app.planner.output.site_map import MapFrame, PlanMap
from app.services import plan_map as service

router = APIRouter(prefix="/missions", tags=["missions"], responses=PROBLEM_RESPONSES)


@router.get(
    "/{mission_id}/map",
    summary="The plan laid out for a map: area, obstacles, cells by first explored instant, robots",
    description=(
        "frame=local: metres of the local frame (origin at the area's south-west corner); "
        "frame=lonlat: WGS84 [lon, lat], for a georeferenced scenario (409 otherwise), with the "
        "grid's corner lattice. 409 with Retry-After while the plan is not ready, as /plan."
    ),
)
async def get_map(
    mission_id: str, engine: EngineDep, settings: SettingsDep, principal: Viewer, frame: MapFrame = "local"
) -> PlanMap:
    tenant = principal.tenant
    return await run_in_threadpool(service.get_plan_map, engine, tenant, mission_id, settings, frame)
