"""Energy profile routes: thin wrappers around :mod:`app.services.profiles`."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from starlette.concurrency import run_in_threadpool

from app.api.body import read_json_body
from app.api.deps import EngineDep, Operator, SettingsDep, Viewer
from app.api.errors import PROBLEM_RESPONSES
from app.api.examples import PROFILE_EXAMPLE
from app.api.schemas import ProfilePublic
from app.services import profiles as service

router = APIRouter(prefix="/profiles", tags=["profiles"], responses=PROBLEM_RESPONSES)

_PROFILE_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {"$ref": "#/components/schemas/EnergyProfile"},
                "example": PROFILE_EXAMPLE,
            }
        },
    }
}


@router.get("", summary="All energy profiles, the paper's and custom ones")
def list_profiles(engine: EngineDep, principal: Viewer) -> list[ProfilePublic]:
    return [ProfilePublic.of(p) for p in service.list_profiles(engine, principal.tenant)]


@router.get("/{name}", summary="One energy profile")
def get_profile(name: str, engine: EngineDep, principal: Viewer) -> ProfilePublic:
    return ProfilePublic.of(service.get_profile(engine, principal.tenant, name))


@router.post("", status_code=201, summary="Store a custom profile", openapi_extra=_PROFILE_BODY)
async def create_profile(
    request: Request, response: Response, engine: EngineDep, settings: SettingsDep, principal: Operator
) -> ProfilePublic:
    body = await read_json_body(request, settings)
    stored = await run_in_threadpool(service.create_profile, engine, principal.tenant, body)
    response.headers["Location"] = f"/profiles/{stored.profile.name}"
    return ProfilePublic.of(stored)


@router.put(
    "/{name}",
    summary="Create or replace a custom profile (200 replaced, 201 created)",
    openapi_extra=_PROFILE_BODY,
)
async def put_profile(
    name: str,
    request: Request,
    response: Response,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Operator,
) -> ProfilePublic:
    body = await read_json_body(request, settings)
    stored, created = await run_in_threadpool(service.put_profile, engine, principal.tenant, name, body)
    if created:
        response.status_code = 201
        response.headers["Location"] = f"/profiles/{name}"
    return ProfilePublic.of(stored)


@router.delete("/{name}", status_code=204, summary="Delete a custom profile no active mission uses")
def delete_profile(name: str, engine: EngineDep, principal: Operator) -> Response:
    service.delete_profile(engine, principal.tenant, name)
    return Response(status_code=204)
