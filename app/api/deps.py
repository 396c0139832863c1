"""Dependencies the routes declare: the settings, engine and dispatcher of this app, and the
principal of the request with the role its route needs."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, cast

from fastapi import Depends, Request
from sqlalchemy.engine import Engine

from app.config import Settings
from app.db.models import Role
from app.services.errors import ForbiddenError
from app.services.keys import Principal, authenticate
from app.services.queue import Dispatcher
from app.services.ratelimit import RateLimiter


def get_settings(request: Request) -> Settings:
    return cast(Settings, request.app.state.settings)


def get_engine(request: Request) -> Engine:
    return cast(Engine, request.app.state.engine)


def get_dispatcher(request: Request) -> Dispatcher:
    return cast(Dispatcher, request.app.state.dispatcher)


SettingsDep = Annotated[Settings, Depends(get_settings)]
EngineDep = Annotated[Engine, Depends(get_engine)]
DispatcherDep = Annotated[Dispatcher, Depends(get_dispatcher)]


def _principal(request: Request, engine: EngineDep) -> Principal:
    """Who the request acts as (401 without a valid key when keys are on), counted against its
    key's request rate (429 beyond it; while open, per client address)."""
    principal = authenticate(
        engine,
        request.headers.get("authorization"),
        open_allowed=bool(request.app.state.open_allowed),
    )
    limiter = cast(RateLimiter, request.app.state.rate_limiter)
    client = request.client.host if request.client is not None else "unknown"
    limiter.hit(f"key:{principal.key_id}" if principal.key_id is not None else f"addr:{client}")
    return principal


def _requiring(role: Role) -> Callable[[Principal], Principal]:
    def check(principal: Annotated[Principal, Depends(_principal)]) -> Principal:
        if not principal.may(role):
            raise ForbiddenError(
                f"a {principal.role.value} key may not do this; it needs the {role.value} role"
            )
        return principal

    return check


Viewer = Annotated[Principal, Depends(_requiring(Role.viewer))]
"""Reads: any valid key."""
Operator = Annotated[Principal, Depends(_requiring(Role.operator))]
"""Creating and cancelling missions, managing the tenant's profiles."""
Admin = Annotated[Principal, Depends(_requiring(Role.admin))]
"""Managing the tenant's API keys."""
