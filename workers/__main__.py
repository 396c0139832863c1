"""``python -m workers``: start a Celery worker with the service's settings."""

from __future__ import annotations

import os

from app.config import get_settings
from app.services.worker_cmd import worker_argv


def main() -> None:
    argv = worker_argv(get_settings())
    os.execv(argv[0], argv)


if __name__ == "__main__":
    main()
