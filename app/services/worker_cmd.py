"""The command line that starts a Celery worker with the service's settings.

``sarplan worker`` execs it; the worker reads the same ``SARPLAN_*`` environment itself."""

from __future__ import annotations

import sys

from app.config import Settings


def worker_argv(
    settings: Settings, *, concurrency: int | None = None, loglevel: str | None = None
) -> list[str]:
    """``python -m celery -A workers.celery_app worker ...`` for the configured queue.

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
    ]
    argv += ["--concurrency", str(concurrency or settings.worker_concurrency)]
    return argv
