"""The FastAPI application: settings, engine and dispatcher live on ``app.state``.

Broker configured: missions go to Celery workers by task name. No broker (embedded mode): the
same runner plans them in child processes of this one. Either way the lifespan runs a
reconciler round at start-up and then every ``reconcile_interval_s``.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import AsyncIterator
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic.json_schema import models_json_schema
from starlette.concurrency import run_in_threadpool

from app.api.errors import install_error_handlers
from app.api.routes import health, missions, profiles
from app.config import Settings, get_settings
from app.db.engine import make_engine
from app.planner import EnergyProfile, Scenario
from app.services.access import DESCRIPTIONS, access_mode, open_allowed, rate_limiter
from app.services.embedded import EmbeddedDispatcher
from app.services.queue import CeleryDispatcher, Dispatcher
from app.services.reconciler import Reconciler, ReconcilerThread

log = logging.getLogger(__name__)

DESCRIPTION = """Mission planning for search-and-rescue robot fleets (minimum fleet size, paths,
battery plans). POST a scenario to /missions, poll the mission, then fetch its plan as JSON or
GeoJSON. Every error is an RFC 9457 problem document."""


def create_app(settings: Settings | None = None, *, bind_host: str = "127.0.0.1") -> FastAPI:
    """The app; ``bind_host`` is the address it is served on (``sarplan serve --host``): with no
    active API key it runs open only on a loopback address, or with ``SARPLAN_AUTH=off``."""
    settings = settings or get_settings()
    allowed_open = open_allowed(settings, bind_host)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        engine = make_engine(settings.database_url)
        dispatcher: Dispatcher = (
            EmbeddedDispatcher(engine, settings) if settings.embedded else CeleryDispatcher(settings)
        )
        app.state.settings = settings
        app.state.engine = engine
        app.state.dispatcher = dispatcher
        app.state.open_allowed = allowed_open
        app.state.rate_limiter = rate_limiter(settings)
        mode = await run_in_threadpool(access_mode, engine, allowed_open, settings)
        log.warning("sarplan API access: %s", DESCRIPTIONS[mode])
        log.info("sarplan API starting (%s mode)", "embedded" if settings.embedded else "broker")
        reconciler = ReconcilerThread(
            Reconciler(engine, dispatcher, settings), settings.reconcile_interval_s, name="sarplan-reconciler"
        )
        reconciler.start()
        try:
            yield
        finally:
            await run_in_threadpool(reconciler.stop)
            close = getattr(dispatcher, "close", None)
            if close is not None:
                await run_in_threadpool(close)
            engine.dispose()

    app = FastAPI(
        title="sarplan",
        version="0.1.0",
        description=DESCRIPTION,
        lifespan=lifespan,
    )
    install_error_handlers(app)
    app.include_router(missions.router)
    app.include_router(profiles.router)
    app.include_router(health.router)
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    return app


def _openapi(app: FastAPI) -> dict[str, Any]:
    """FastAPI's schema plus the request bodies the routes parse themselves (so that the
    planner, not FastAPI, reports invalid fields)."""
    if app.openapi_schema is None:
        schema = get_openapi(
            title=app.title, version=app.version, description=app.description, routes=app.routes
        )
        _, defs = models_json_schema(
            [(Scenario, "validation"), (EnergyProfile, "validation")],
            ref_template="#/components/schemas/{model}",
        )
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        for name, definition in defs.get("$defs", {}).items():
            components.setdefault(name, definition)
        app.openapi_schema = schema
    return app.openapi_schema
