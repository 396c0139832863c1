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

import anyio
from fastapi import FastAPI
from starlette.concurrency import run_in_threadpool

from app.api.cache import STATUS_CACHE_ENTRIES, FinishedDocuments
from app.api.documents import StoredDocuments
from app.api.errors import install_error_handlers
from app.api.http import install_http_middleware
from app.api.openapi import build_openapi
from app.api.routes import (
    dashboard,
    events,
    executions,
    exports,
    figures,
    health,
    keys,
    me,
    missions,
    plan_map,
    profiles,
    studies,
)
from app.api.routes.events import StreamSlots
from app.api.storable import RefuseUnstorableText
from app.api.validation_gate import ValidationGate
from app.config import Settings, get_settings
from app.db.engine import make_engine
from app.services.access import DESCRIPTIONS, access_mode, failed_authentications, open_allowed, rate_limiter
from app.services.embedded import EmbeddedDispatcher
from app.services.keys import Authenticator
from app.services.notify import LocalNotifier, RedisNotifier
from app.services.queue import CeleryDispatcher, Dispatcher
from app.services.reconciler import Reconciler, ReconcilerThread
from app.services.render_process import RenderProcess

log = logging.getLogger(__name__)

PAGE_THREADS = 2
"""Request threads that build pages of ``GET /missions`` at once (the others wait their turn off
the GIL). A page of 100 costs a few ms of CPU; 40 of them in 40 threads took the GIL from the
event loop for hundreds of ms, so that every other client's poll waited behind them."""

DESCRIPTION = """Mission planning for search-and-rescue robot fleets (minimum fleet size, paths,
battery plans). POST a scenario to /missions, poll the mission, then fetch its plan as JSON,
GeoJSON, MF-JSON, KML, GPX, CSV or Nav2 waypoints. Every error is an RFC 9457 problem document."""


def create_app(
    settings: Settings | None = None, *, bind_host: str = "127.0.0.1", port: int | None = None
) -> FastAPI:
    """The app; ``bind_host`` and ``port`` are where it is served (``sarplan serve --host
    --port``): with no active API key it runs open only on a loopback address, or with
    ``SARPLAN_AUTH=off``, and then answers only to its own names (:mod:`app.api.hosts`; without
    ``port``, the port each request came in on)."""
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
        app.state.auth_failures = failed_authentications(settings)
        app.state.authenticator = Authenticator(
            engine, open_allowed=allowed_open, ttl_s=settings.auth_cache_s
        )
        app.state.status_cache = FinishedDocuments(STATUS_CACHE_ENTRIES)
        app.state.page_threads = anyio.CapacityLimiter(PAGE_THREADS)
        app.state.documents = StoredDocuments(engine, RenderProcess(settings))
        app.state.validation_gate = ValidationGate(
            settings.validation_concurrency, settings.validation_wait_s
        )
        app.state.notifier = (
            RedisNotifier(settings.broker_url, settings.task_queue)
            if settings.broker_url
            else LocalNotifier()
        )
        app.state.stream_slots = StreamSlots()
        try:
            mode = await run_in_threadpool(access_mode, engine, allowed_open, settings)
            log.warning("sarplan API access: %s", DESCRIPTIONS[mode])
        except Exception as exc:
            # The API starts while the database is down (it answers 503 until it is back).
            log.warning("sarplan API access not known yet: the database is unreachable (%s)", exc)
        log.info("sarplan API starting (%s mode)", "embedded" if settings.embedded else "broker")
        reconciler = ReconcilerThread(
            Reconciler(engine, dispatcher, settings), settings.reconcile_interval_s, name="sarplan-reconciler"
        )
        reconciler.start()
        try:
            yield
        finally:
            await run_in_threadpool(reconciler.stop)
            await run_in_threadpool(app.state.notifier.close)
            await run_in_threadpool(app.state.documents.renderer.close)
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
    # Innermost: no route (and no query) ever sees text the database cannot store.
    app.add_middleware(RefuseUnstorableText)
    install_http_middleware(app, settings, port=port, bind_host=bind_host)
    app.include_router(missions.router)
    app.include_router(executions.router)
    app.include_router(events.router)
    app.include_router(figures.router)
    app.include_router(studies.router)
    app.include_router(exports.router)
    app.include_router(plan_map.router)
    app.include_router(profiles.router)
    app.include_router(keys.router)
    app.include_router(me.router)
    app.include_router(health.router)
    app.include_router(dashboard.router)
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    return app


def _openapi(app: FastAPI) -> dict[str, Any]:
    """The OpenAPI document of :mod:`app.api.openapi`, built once."""
    if app.openapi_schema is None:
        app.openapi_schema = build_openapi(app)
    return app.openapi_schema
