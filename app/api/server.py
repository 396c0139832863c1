"""``sarplan serve``: migrate the database, then serve the API with uvicorn."""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import signal
import socket

import uvicorn

from app.api.connections import accept_backlog, connection_budget, guarded_protocol
from app.api.main import create_app
from app.config import Settings, get_settings
from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.services.access import DESCRIPTIONS, StartupRefused, check_startup

log = logging.getLogger(__name__)


def serve(host: str, port: int, workers: int | None = None) -> None:
    """Apply Alembic migrations, check that the service may run on ``host`` (StartupRefused when
    it would be open to other machines), then run the API (embedded mode unless a broker is set)
    in ``workers`` processes (default SARPLAN_API_WORKERS)."""
    settings = get_settings()
    logging.basicConfig(level=settings.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    processes = workers if workers is not None else settings.api_workers
    if processes > 1 and settings.embedded:
        raise StartupRefused(
            f"{processes} API processes need a broker (SARPLAN_BROKER_URL): in embedded mode missions "
            "plan inside the one API process and its event streams are woken in-process"
        )
    upgrade(settings.database_url, migrations_dir=settings.migrations_dir)
    engine = make_engine(settings.database_url)
    try:
        mode = check_startup(engine, settings, host)
    finally:
        engine.dispose()
    log.warning("sarplan on %s:%s: %s", host, port, DESCRIPTIONS[mode])
    if processes == 1:
        _run(settings, host, port, None)
        return
    log.warning("sarplan on %s:%s: %d API processes", host, port, processes)
    _prefork(settings, host, port, processes)


def _run(settings: Settings, host: str, port: int, sock: socket.socket | None) -> None:
    """One API process: the app, then uvicorn (on ``sock``, a listening socket shared with the
    other processes, when given)."""
    app = create_app(settings, bind_host=host, port=port)
    quiet_collector()
    max_connections = connection_budget(settings.max_connections)
    config = uvicorn.Config(
        app,
        host=host,
        port=port,
        log_level=settings.log_level.lower(),
        http=guarded_protocol(settings, max_connections),
        timeout_keep_alive=settings.keep_alive_timeout_s,
        backlog=accept_backlog(max_connections),
    )
    server = uvicorn.Server(config)
    server.run(sockets=[sock] if sock is not None else None)
    if not server.started:
        raise SystemExit(3)  # as uvicorn.run: it could not start (the port taken, say)


def _prefork(settings: Settings, host: str, port: int, processes: int) -> None:
    """``processes`` API processes accepting on one listening socket (the kernel hands each
    connection to one of them), each building its app after the fork (its own engine, Redis
    clients and threads). SIGTERM or SIGINT to this process stops them all; if one of them
    ends, the others are stopped and this process exits with an error, so that a supervisor
    restarts the service whole."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host.strip("[]"), port))
    sock.listen(accept_backlog(settings.max_connections))
    running: set[int] = set()
    stopping = False

    def stop(_signum: int = signal.SIGTERM, _frame: object = None) -> None:
        nonlocal stopping
        stopping = True
        for child in running:
            with contextlib.suppress(ProcessLookupError):
                os.kill(child, signal.SIGTERM)

    # Before the forks, so that a signal never finds this process without them.
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    for _ in range(processes):
        pid = os.fork()
        if pid == 0:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)  # uvicorn sets its own
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            code = 0
            try:
                _run(settings, host, port, sock)
            except BaseException:
                log.exception("an API process failed")
                code = 1
            finally:
                os._exit(code)
        running.add(pid)
    sock.close()
    failed = False
    while running:
        pid, status = os.wait()
        running.discard(pid)
        code = os.waitstatus_to_exitcode(status)
        # uvicorn ends by raising the signal it was stopped with again: asked to, that is no error.
        failed = failed or not (code == 0 or (stopping and code == -signal.SIGTERM))
        stop()  # one has ended: the service runs whole or not at all
    if failed:
        raise SystemExit(1)


def quiet_collector() -> None:
    """Keep the cyclic garbage collector off what lives as long as the process.

    Everything imported and built so far (the modules, the app, its routes and schemas: a few
    hundred thousand objects) is moved out of the collector's generations (``gc.freeze``), so a
    full collection walks only what requests made since, instead of stopping the event loop for
    50-150 ms on this machine in the middle of a burst of polls (the status poll's p99 tail,
    ``bench/results/heavy_reads.md``). Garbage made before is collected first."""
    gc.collect()
    gc.freeze()
