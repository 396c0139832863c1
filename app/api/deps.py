"""Dependencies the routes declare: the settings, engine and dispatcher of this app, and the
principal of the request with the role its route needs."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Annotated, cast

from fastapi import Depends, Request
from sqlalchemy.engine import Engine
from starlette.concurrency import run_in_threadpool

from app.api.validation_gate import ValidationGate
from app.config import Settings
from app.db.models import Role
from app.services.auth_failures import FailedAuthentications
from app.services.errors import ForbiddenError, InvalidKeyError
from app.services.keys import Authenticator, Principal
from app.services.queue import Dispatcher
from app.services.ratelimit import RateLimiter

# The dependencies that only read app.state are coroutines: FastAPI runs a plain function
# dependency in a worker thread, a hop that costs more than the read.


async def get_settings(request: Request) -> Settings:
    return cast(Settings, request.app.state.settings)


async def get_engine(request: Request) -> Engine:
    return cast(Engine, request.app.state.engine)


async def get_dispatcher(request: Request) -> Dispatcher:
    return cast(Dispatcher, request.app.state.dispatcher)


async def get_authenticator(request: Request) -> Authenticator:
    return cast(Authenticator, request.app.state.authenticator)


async def get_validation_gate(request: Request) -> ValidationGate:
    return cast(ValidationGate, request.app.state.validation_gate)


SettingsDep = Annotated[Settings, Depends(get_settings)]
EngineDep = Annotated[Engine, Depends(get_engine)]
DispatcherDep = Annotated[Dispatcher, Depends(get_dispatcher)]
ValidationGateDep = Annotated[ValidationGate, Depends(get_validation_gate)]
"""Where a route runs the validation of a request body (``app.api.validation_gate``)."""


async def _principal(request: Request) -> Principal:
    """Who the request acts as (401 without a valid key when keys are on), counted against its
    key's request rate (429 beyond it; while open, per client address). A check remembered by
    the authenticator costs no database query (and no thread). An address with too many failed
    authentications this minute gets 429 for a key before the key is looked at."""
    authenticator = cast(Authenticator, request.app.state.authenticator)
    failures = cast(FailedAuthentications, request.app.state.auth_failures)
    authorization = request.headers.get("authorization")
    client = request.client.host if request.client is not None else "unknown"
    if authorization is not None:
        failures.check(client)
    try:
        principal = authenticator.cached(authorization)
        if principal is None:
            principal = await run_in_threadpool(authenticator.authenticate, authorization)
    except InvalidKeyError as refusal:
        failures.record(client, authorization, refusal)
        raise
    limiter = cast(RateLimiter, request.app.state.rate_limiter)
    limiter.hit(principal.bucket(client))
    return principal


def _requiring(role: Role) -> Callable[[Principal], Awaitable[Principal]]:
    async def check(principal: Annotated[Principal, Depends(_principal)]) -> Principal:
        if not principal.may(role):
            needed = "the robot, operator or admin role" if role is Role.robot else f"the {role.value} role"
            raise ForbiddenError(f"a {principal.role.value} key may not do this; it needs {needed}")
        return principal

    return check


Viewer = Annotated[Principal, Depends(_requiring(Role.viewer))]
"""Reads: any valid key."""
Operator = Annotated[Principal, Depends(_requiring(Role.operator))]
"""Creating and cancelling missions, managing the tenant's profiles."""
Admin = Annotated[Principal, Depends(_requiring(Role.admin))]
"""Managing the tenant's API keys."""
Robot = Annotated[Principal, Depends(_requiring(Role.robot))]
"""Posting field reports: robot keys, and operators' and admins'."""
AuthenticatorDep = Annotated[Authenticator, Depends(get_authenticator)]


async def _keyed_admin(principal: Admin) -> Principal:
    """An admin who presented a key. While the service runs open every request is the admin, a
    web page's too (a DNS-rebinding page that passed the Host check, a script of another local
    user): a key made over HTTP then would end open mode and lock the local user out."""
    if principal.key_id is None:
        raise ForbiddenError(
            "no API key is active, so the service runs open and keys are not created over HTTP: "
            "the first key comes from 'sarplan keys create --tenant NAME --role admin' on the server"
        )
    return principal


KeyedAdmin = Annotated[Principal, Depends(_keyed_admin)]
"""Creating keys: an admin's key, never the open principal."""
