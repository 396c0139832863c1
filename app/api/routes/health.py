"""Liveness and readiness."""

from __future__ import annotations

import logging

import sqlalchemy as sa
from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from app.api.deps import DispatcherDep, EngineDep, SettingsDep
from app.api.schemas import Health
from app.services.access import DESCRIPTIONS, access_mode
from app.services.errors import ServiceUnavailableError

log = logging.getLogger(__name__)
router = APIRouter(tags=["health"])


@router.get("/healthz", summary="The process is up, and whether it needs API keys")
def healthz(request: Request, engine: EngineDep, settings: SettingsDep) -> Health:
    try:
        mode = access_mode(engine, bool(request.app.state.open_allowed), settings)
    except Exception as exc:
        # Liveness does not depend on the database; /readyz reports it.
        log.warning("access mode unknown: %s", exc)
        return Health(status="ok", access="unknown")
    return Health(status="ok", access=mode.value, access_detail=DESCRIPTIONS[mode])


@router.get(
    "/readyz",
    response_model_exclude_none=True,
    summary="The database and, when configured, the broker are reachable",
)
async def readyz(engine: EngineDep, dispatcher: DispatcherDep, settings: SettingsDep) -> Health:
    checks: dict[str, str] = {}
    failures: list[str] = []

    def database() -> None:
        with engine.connect() as connection:
            connection.execute(sa.text("SELECT 1"))

    for name, check in (
        ("database", database),
        ("broker" if not settings.embedded else "embedded_pool", dispatcher.ping),
    ):
        try:
            await run_in_threadpool(check)
            checks[name] = "ok"
        except Exception as exc:
            log.warning("readiness check %s failed: %s", name, exc)
            checks[name] = "unreachable"
            failures.append(name)
    if failures:
        raise ServiceUnavailableError(f"not ready: {', '.join(failures)} unreachable")
    return Health(status="ok", checks=checks)
