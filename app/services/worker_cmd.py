"""The command line that starts a Celery worker with the service's settings.

``sarplan worker`` execs it; the worker reads the same ``SARPLAN_*`` environment itself."""

from __future__ import annotations

import os
import secrets
import sys

from app.config import Settings


def default_nodename() -> str:
    """``sarplan-<pid>-<6 hex digits>@%h``: unique among the workers of a host.

    Celery's own default, ``celery@%h``, is the same for every worker of a host, and a worker's
    missions are named after its node (``<node>:<pid>``). The pid tells an operator which process
    it is; the random part keeps two workers apart whose pids agree (containers sharing a
    hostname, each worker pid 1). Celery expands ``%h`` to the host's name."""
    return f"sarplan-{os.getpid()}-{secrets.token_hex(3)}@%h"


def worker_argv(
    settings: Settings,
    *,
    concurrency: int | None = None,
    loglevel: str | None = None,
    nodename: str | None = None,
) -> list[str]:
    """``python -m celery -A workers.celery_app worker ...`` for the configured queue, under
    ``nodename`` (Celery's ``--hostname``; :func:`default_nodename` when not given).

    Raises ValueError in embedded mode: without a broker there is nothing for a worker to do
    (``sarplan serve`` plans in-process)."""
    if settings.embedded:
        raise ValueError(
            "SARPLAN_BROKER_URL is not set: in embedded mode `sarplan serve` plans missions "
            "itself; set SARPLAN_BROKER_URL (and SARPLAN_DATABASE_URL) to run workers"
        )
    argv = [
        sys.executable,
        "-m",
        "celery",
        "-A",
        "workers.celery_app",
        "worker",
        "--queues",
        settings.task_queue,
        "--loglevel",
        loglevel or settings.log_level,
        "--pool",
        "prefork",
        "--hostname",
        nodename or default_nodename(),
    ]
    argv += ["--concurrency", str(concurrency or settings.worker_concurrency)]
    return argv
