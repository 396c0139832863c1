"""``sarplan serve``: migrate the database, then serve the API with uvicorn."""

from __future__ import annotations

import logging

import uvicorn

from app.api.main import create_app
from app.config import get_settings
from app.db.migrate import upgrade


def serve(host: str, port: int) -> None:
    """Apply Alembic migrations, then run the API (embedded mode unless a broker is set)."""
    settings = get_settings()
    logging.basicConfig(level=settings.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    upgrade(settings.database_url, migrations_dir=settings.migrations_dir)
    uvicorn.run(create_app(settings), host=host, port=port, log_level=settings.log_level.lower())
