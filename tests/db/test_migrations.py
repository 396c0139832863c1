"""Alembic builds, removes and rebuilds the schema on PostgreSQL and SQLite, and the models
match the migrations (what `alembic check` does)."""

from __future__ import annotations

import json
import multiprocessing
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest
import sqlalchemy as sa
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext

from app.db.migrate import downgrade, upgrade
from app.db.models import SQLModel
from app.planner import builtin_profiles
from tests.conftest import PG_URL, drop_database, recreate_database

TABLES = {
    "api_keys",
    "tenants",
    "alembic_version",
    "missions",
    "mission_attempts",
    "plans",
    "rendered_documents",
    "profiles",
    "studies",
    "trials",
    "executions",
    "execution_reports",
    "execution_robots",
    "execution_cells",
    "execution_alerts",
}


@pytest.fixture(params=["postgresql", "sqlite"])
def empty_database(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'migrations.db'}"
        return
    url = sa.engine.make_url(PG_URL)
    url = url.set(database=f"{url.database}_migrations")
    yield recreate_database(url.render_as_string(hide_password=False))
    drop_database(url.render_as_string(hide_password=False))


def _tables(url: str) -> set[str]:
    engine = sa.create_engine(url, poolclass=sa.pool.NullPool)
    try:
        return set(sa.inspect(engine).get_table_names())
    finally:
        engine.dispose()


def _profiles(url: str) -> dict[str, dict[str, object]]:
    engine = sa.create_engine(url, poolclass=sa.pool.NullPool)
    try:
        with engine.connect() as conn:
            rows = conn.execute(sa.text("SELECT name, builtin, document FROM profiles")).all()
    finally:
        engine.dispose()
    out = {}
    for name, builtin, document in rows:
        assert builtin
        out[name] = document if isinstance(document, dict) else json.loads(document)
    return out


def test_upgrade_downgrade_upgrade(empty_database: str) -> None:
    upgrade(empty_database)
    assert _tables(empty_database) == TABLES
    downgrade(empty_database, "base")
    assert _tables(empty_database) == {"alembic_version"}
    upgrade(empty_database)
    assert _tables(empty_database) == TABLES


def test_seeded_profiles_are_the_planners_builtins(empty_database: str) -> None:
    upgrade(empty_database)
    expected = {n: p.model_dump(mode="json", exclude_none=True) for n, p in builtin_profiles().items()}
    assert _profiles(empty_database) == expected


def test_models_match_the_migrations(empty_database: str) -> None:
    upgrade(empty_database)
    engine = sa.create_engine(empty_database, poolclass=sa.pool.NullPool)
    try:
        with engine.connect() as conn:
            context = MigrationContext.configure(conn, opts={"compare_type": True, "render_as_batch": True})
            assert compare_metadata(context, SQLModel.metadata) == []
    finally:
        engine.dispose()


def test_processes_starting_together_on_one_sqlite_file_migrate_one_at_a_time(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'shared.db'}"
    with ProcessPoolExecutor(max_workers=3, mp_context=multiprocessing.get_context("spawn")) as pool:
        for future in [pool.submit(upgrade, url) for _ in range(3)]:
            future.result()
    assert _tables(url) == TABLES


def _columns(url: str, table: str) -> set[str]:
    engine = sa.create_engine(url, poolclass=sa.pool.NullPool)
    try:
        return {column["name"] for column in sa.inspect(engine).get_columns(table)}
    finally:
        engine.dispose()


STUDY_COLUMNS = {"study_id", "study_index", "curve_fleet_sizes"}
BEFORE_STUDIES = "c3e8f1a2b7d5"


def test_the_studies_migration_goes_down_and_up_again(empty_database: str) -> None:
    upgrade(empty_database)
    downgrade(empty_database, BEFORE_STUDIES)
    assert "studies" not in _tables(empty_database)
    assert not STUDY_COLUMNS & _columns(empty_database, "missions")
    upgrade(empty_database)
    assert _columns(empty_database, "missions") >= STUDY_COLUMNS
    assert {"id", "tenant", "name", "request", "parameters", "request_hash", "idempotency_key",
            "created_at", "canceled_at"} == _columns(empty_database, "studies")  # fmt: skip


def test_a_study_point_has_its_index_once(empty_database: str) -> None:
    upgrade(empty_database)
    engine = sa.create_engine(empty_database, poolclass=sa.pool.NullPool)
    now = "2026-12-17 12:00:00+00:00"
    mission = (
        "INSERT INTO missions (id, tenant, name, status, scenario, request_hash, profile, attempt, "
        "created_at, release_requested, study_id, study_index) VALUES (:id, 'default', 'm', 'queued', "
        "'{}', 'h', '{}', 0, :now, false, :study, :index)"
    )
    try:
        with engine.begin() as conn:
            if engine.dialect.name == "sqlite":
                conn.execute(sa.text("PRAGMA foreign_keys = ON"))
            conn.execute(
                sa.text(
                    "INSERT INTO studies (id, tenant, name, request, parameters, request_hash, created_at) "
                    "VALUES ('s1', 'default', 's', '{}', '[]', 'h', :now)"
                ),
                {"now": now},
            )
            conn.execute(sa.text(mission), {"id": "m0", "now": now, "study": "s1", "index": 0})
        bad = [
            {"id": "m1", "now": now, "study": "s1", "index": 0},  # the same index twice
            {"id": "m2", "now": now, "study": "s1", "index": None},  # a point without its index
            {"id": "m3", "now": now, "study": None, "index": 1},  # an index without its study
            {"id": "m4", "now": now, "study": "nope", "index": 1},  # an unknown study
        ]
        for values in bad:
            with pytest.raises(sa.exc.IntegrityError), engine.begin() as conn:
                if engine.dialect.name == "sqlite":
                    conn.execute(sa.text("PRAGMA foreign_keys = ON"))
                conn.execute(sa.text(mission), values)
    finally:
        engine.dispose()
