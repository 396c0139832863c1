"""Apply Alembic migrations from code (``sarplan serve``, the Docker entrypoint, the tests)."""

from __future__ import annotations

import fcntl
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import sqlalchemy as sa
from alembic import command
from alembic.config import Config

_REPO_ROOT = Path(__file__).resolve().parents[2]


def _find_migrations(migrations_dir: Path | None) -> Path:
    candidates = (
        [migrations_dir] if migrations_dir else [_REPO_ROOT / "migrations", Path.cwd() / "migrations"]
    )
    for candidate in candidates:
        if (candidate / "env.py").is_file():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"no Alembic migrations folder found (tried {tried})")


def alembic_config(database_url: str, migrations_dir: Path | None = None) -> Config:
    """An Alembic Config for ``database_url`` that leaves the application's logging alone."""
    config = Config()
    config.set_main_option("script_location", str(_find_migrations(migrations_dir)))
    # ConfigParser interpolation: a literal % in a password must be doubled.
    config.set_main_option("sqlalchemy.url", database_url.replace("%", "%%"))
    config.attributes["configure_logger"] = False
    return config


def upgrade(database_url: str, revision: str = "head", migrations_dir: Path | None = None) -> None:
    """Migrate to ``revision``. Processes starting together migrate one at a time: PostgreSQL
    through an advisory lock (migrations/env.py), a SQLite file through a lock file beside it."""
    with _sqlite_file_lock(database_url):
        command.upgrade(alembic_config(database_url, migrations_dir), revision)


@contextmanager
def _sqlite_file_lock(database_url: str) -> Iterator[None]:
    url = sa.engine.make_url(database_url)
    if url.get_backend_name() != "sqlite" or not url.database or url.database == ":memory:":
        yield
        return
    lock_path = Path(url.database).with_name(Path(url.database).name + ".migrate.lock")
    with lock_path.open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def downgrade(database_url: str, revision: str, migrations_dir: Path | None = None) -> None:
    command.downgrade(alembic_config(database_url, migrations_dir), revision)
