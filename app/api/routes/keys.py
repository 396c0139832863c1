"""The tenant's API keys, for its admins: list, create (the key is shown once), revoke.

The first key of a tenant comes from ``sarplan keys create`` on the server; after that a tenant
admin manages the tenant's keys here. While the service runs open no key is created here (403):
the first key always comes from the command line. Another tenant's keys are unknown (404).
"""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool

from app.api.body import read_json_body
from app.api.deps import Admin, AuthenticatorDep, EngineDep, KeyedAdmin, SettingsDep
from app.api.errors import PROBLEM_RESPONSES
from app.api.schemas import KeyCreated, KeyPublic, KeyRequest
from app.planner import FieldIssue, InvalidScenarioError
from app.services import keys as service

router = APIRouter(prefix="/keys", tags=["keys"], responses=PROBLEM_RESPONSES)

_KEY_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {"$ref": "#/components/schemas/KeyRequest"},
                "example": {"role": "viewer", "label": "wall screen"},
            }
        },
    }
}


@router.get("", summary="The tenant's API keys (never the keys themselves)")
def list_keys(engine: EngineDep, principal: Admin) -> list[KeyPublic]:
    return [KeyPublic.of(k) for k in service.list_keys(engine, tenant=principal.tenant)]


@router.post(
    "",
    status_code=201,
    summary="Create a key in the tenant; the key is in this answer only",
    openapi_extra=_KEY_BODY,
)
async def create_key(
    request: Request,
    response: Response,
    engine: EngineDep,
    settings: SettingsDep,
    authenticator: AuthenticatorDep,
    principal: KeyedAdmin,
) -> KeyCreated:
    body = await read_json_body(request, settings)
    try:
        asked = KeyRequest.model_validate(body)
    except ValidationError as exc:
        raise InvalidScenarioError([FieldIssue(tuple(e["loc"]), e["msg"]) for e in exc.errors()]) from None
    created = await run_in_threadpool(
        service.create_key, engine, tenant=principal.tenant, role=asked.role.value, label=asked.label
    )
    authenticator.forget()
    response.headers["Location"] = f"/keys/{created.info.id}"
    return KeyCreated.of_created(created)


@router.delete("/{key_id}", summary="Revoke one of the tenant's keys (it is refused from now on)")
def revoke_key(
    key_id: int, engine: EngineDep, authenticator: AuthenticatorDep, principal: Admin
) -> KeyPublic:
    revoked = service.revoke_key(engine, key_id, tenant=principal.tenant)
    authenticator.forget()  # refused by this process at once
    return KeyPublic.of(revoked)
