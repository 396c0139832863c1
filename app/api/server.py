"""``sarplan serve``: migrate the database, then serve the API with uvicorn."""

from __future__ import annotations

import gc
import logging

import uvicorn

from app.api.connections import accept_backlog, connection_budget, guarded_protocol
from app.api.main import create_app
from app.config import get_settings
from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.services.access import DESCRIPTIONS, check_startup

log = logging.getLogger(__name__)


def serve(host: str, port: int) -> None:
    """Apply Alembic migrations, check that the service may run on ``host`` (StartupRefused when
    it would be open to other machines), then run the API (embedded mode unless a broker is set)."""
    settings = get_settings()
    logging.basicConfig(level=settings.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    upgrade(settings.database_url, migrations_dir=settings.migrations_dir)
    engine = make_engine(settings.database_url)
    try:
        mode = check_startup(engine, settings, host)
    finally:
        engine.dispose()
    log.warning("sarplan on %s:%s: %s", host, port, DESCRIPTIONS[mode])
    app = create_app(settings, bind_host=host, port=port)
    quiet_collector()
    max_connections = connection_budget(settings.max_connections)
    uvicorn.run(
        app,
        host=host,
        port=port,
        log_level=settings.log_level.lower(),
        http=guarded_protocol(settings, max_connections),
        timeout_keep_alive=settings.keep_alive_timeout_s,
        backlog=accept_backlog(max_connections),
    )


def quiet_collector() -> None:
    """Keep the cyclic garbage collector off what lives as long as the process.

    Everything imported and built so far (the modules, the app, its routes and schemas: a few
    hundred thousand objects) is moved out of the collector's generations (``gc.freeze``), so a
    full collection walks only what requests made since, instead of stopping the event loop for
    50-150 ms on this machine in the middle of a burst of polls (the status poll's p99 tail,
    ``bench/results/heavy_reads.md``). Garbage made before is collected first."""
    gc.collect()
    gc.freeze()
