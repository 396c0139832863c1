"""Fixtures for the service tests: real PostgreSQL, real Redis, a real Celery worker subprocess.

A missing service is an error, never a skip. Planner tests (tests/planner) use none of these.

Environment:
- ``SARPLAN_TEST_DATABASE_URL`` (default: database ``sarplan_test_<run id>`` on
  ``postgresql+psycopg://postgres@127.0.0.1:5432``): created afresh for this run and dropped at
  its end, so two runs on one machine never share a database.
- ``SARPLAN_TEST_REDIS_URL`` (default ``redis://127.0.0.1:6379/15``): this run's Celery queue is
  ``sarplan-test-<run id>``; nothing else in that Redis database is touched.
- ``SARPLAN_TEST_RUN_ID`` (default: this process's pid and start time). Under pytest-xdist
  each worker adds its name (``gw0``, ...) to the run id and to the database name.
"""

from __future__ import annotations

import copy
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import psycopg
import pytest
import redis
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.api.main import create_app
from app.config import Settings
from app.db import repository as repo
from app.db.engine import make_engine, session_scope
from app.db.migrate import upgrade
from app.db.models import Mission
from app.services.worker_cmd import worker_argv

REPO = Path(__file__).resolve().parents[1]
SCENARIO_DIRS = (REPO / "examples", REPO.parent / "shared" / "scenarios")
# Under pytest-xdist each worker process (gw0, gw1, ...) is a run of its own.
_XDIST_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
_BASE_RUN_ID = os.environ.get("SARPLAN_TEST_RUN_ID") or f"{os.getpid()}_{int(time.time())}"
RUN_ID = f"{_BASE_RUN_ID}_{_XDIST_WORKER}" if _XDIST_WORKER else _BASE_RUN_ID
TEST_QUEUE = f"sarplan-test-{RUN_ID}"
TEST_RATE = 1_000_000
"""Per-key request rate of the test apps: tests poll freely; the rate limit tests set their own."""
TEST_HOSTS = ["testserver"]
"""SARPLAN_ALLOWED_HOSTS of the in-process test apps: the Host Starlette's TestClient sends (an
open service would answer only to its loopback names). tests/api/test_host_check.py tests the
defaults."""
# Georeference for the paper's (local-frame) scenarios, so that their plans render as GeoJSON.
TEST_ORIGIN = {"lon": 11.3426, "lat": 44.4949}
FINISHED = {"succeeded", "failed", "canceled"}


def _test_database_url() -> str:
    given = os.environ.get("SARPLAN_TEST_DATABASE_URL")
    if not given:
        return f"postgresql+psycopg://postgres@127.0.0.1:5432/sarplan_test_{RUN_ID}"
    if not _XDIST_WORKER:
        return given
    url = sa.engine.make_url(given)
    return url.set(database=f"{url.database}_{_XDIST_WORKER}").render_as_string(hide_password=False)


PG_URL = _test_database_url()
REDIS_URL = os.environ.get("SARPLAN_TEST_REDIS_URL", "redis://127.0.0.1:6379/15")


def _admin(url: str) -> tuple[str, str]:
    parsed = sa.engine.make_url(url)
    admin = parsed.set(drivername="postgresql", database="postgres")
    return admin.render_as_string(hide_password=False), str(parsed.database)


def recreate_database(url: str) -> str:
    """Drop and create the PostgreSQL database named in ``url``; raise if the server is down."""
    conninfo, name = _admin(url)
    with psycopg.connect(conninfo, autocommit=True, connect_timeout=5) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        conn.execute(f'CREATE DATABASE "{name}"')
    return url


def drop_database(url: str) -> None:
    conninfo, name = _admin(url)
    with psycopg.connect(conninfo, autocommit=True, connect_timeout=5) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def load_scenario(name: str, *, georeferenced: bool = True) -> dict[str, Any]:
    """A scenario from examples/ (else ../shared/scenarios), with an origin added if asked."""
    for folder in SCENARIO_DIRS:
        path = folder / f"{name}.json"
        if path.is_file():
            data: dict[str, Any] = json.loads(path.read_text())
            if georeferenced and "polygon" not in data["area"]:
                data["area"].setdefault("origin", dict(TEST_ORIGIN))
            return data
    raise FileNotFoundError(f"scenario {name} not found in {SCENARIO_DIRS}")


def slow_scenario() -> dict[str, Any]:
    """A serpentine maze where energy binds: fleet sizes 1-6 fall to the counting bounds (the
    transit bound among them), then each further size takes HiGHS seconds (measured: about 5 s
    each for 7 and 8), so a cancel lands in the middle of the search."""
    walls = [(100, 0), (300, 100), (500, 0)]
    return {
        "name": "slow-search",
        "area": {"width_m": 700, "height_m": 700},
        "cell_size_m": 100,
        "speed_mps": 1.0,
        "start": {"x_m": 50, "y_m": 50},
        "obstacles": [{"x_m": x, "y_m": y, "width_m": 100, "height_m": 600} for x, y in walls],
        "exploration_rate": 0.95,
        "target_response_time_s": 2400,
        "fleet": {"profile": "quadruped", "available": 16},
        "solver": {"time_limit_s": 2},
    }


def quadruped_block() -> dict[str, Any]:
    """500 x 500 m at 10 m cells, 10% obstacles, quadrupeds at 1 m/s: the transit bound leaves
    19 robots open, a first greedy plan needs more, and the search then takes seconds per size."""
    rng = random.Random(0)
    blocked = [[c, r] for r in range(50) for c in range(50) if (c, r) != (0, 0) and rng.random() < 0.1]
    return {
        "name": "quadruped-500m",
        "area": {"width_m": 500, "height_m": 500},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "start": {"x_m": 5, "y_m": 5},
        "blocked_cells": blocked,
        "exploration_rate": 0.7,
        "target_response_time_s": 1800,
        "fleet": {"profile": "quadruped", "available": 40},
    }


def small_scenario(**changes: Any) -> dict[str, Any]:
    """A valid 3x3 scenario (plans in well under a second) to vary field by field."""
    data: dict[str, Any] = {
        "name": "small",
        "area": {"width_m": 30, "height_m": 30, "origin": dict(TEST_ORIGIN)},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "exploration_rate": 0.5,
        "target_response_time_s": 40,
        "fleet": {"profile": "wheeled", "available": 2},
    }
    data = copy.deepcopy(data)
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


def wait_for_status(
    client: TestClient,
    mission_id: str,
    statuses: set[str],
    *,
    timeout_s: float = 120.0,
    until: Callable[[dict[str, Any]], bool] | None = None,
) -> dict[str, Any]:
    """Poll GET /missions/{id} until its status is in ``statuses`` (and ``until`` holds)."""
    deadline = time.monotonic() + timeout_s
    body: dict[str, Any] = {}
    while time.monotonic() < deadline:
        response = client.get(f"/missions/{mission_id}")
        assert response.status_code == 200, response.text
        body = response.json()
        if body["status"] in statuses and (until is None or until(body)):
            return body
        time.sleep(0.2)
    raise AssertionError(f"mission {mission_id} never reached {statuses}; last: {body}")


def mission_row(engine: Engine, mission_id: str) -> Mission:
    """The mission's row as stored now (the test fails if there is none)."""
    with session_scope(engine) as session:
        mission = repo.get_mission(session, mission_id)
        assert mission is not None
        return mission


# --- PostgreSQL and Redis -----------------------------------------------------------------------


@pytest.fixture(scope="session")
def pg_url() -> Iterator[str]:
    """A fresh test database on the real PostgreSQL, migrated to head by Alembic (dropped at
    the end of the run)."""
    recreate_database(PG_URL)
    upgrade(PG_URL)
    yield PG_URL
    drop_database(PG_URL)


@pytest.fixture(scope="session")
def pg_engine(pg_url: str) -> Iterator[Engine]:
    engine = make_engine(pg_url)
    yield engine
    engine.dispose()


def clear_missions(engine: Engine) -> None:
    """Empty the mission tables between tests.

    The Celery worker may still be finishing a mission that a test posted and did not wait for;
    deleting under it can deadlock with its writes. So wait (bounded) until it runs nothing
    (missions that tests claimed by hand, under made-up worker names, are not waited for),
    and retry the deletes if PostgreSQL still picks them as a deadlock victim."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        with engine.connect() as conn:
            busy = conn.execute(
                sa.text(
                    "SELECT count(*) FROM missions WHERE status IN ('running', 'canceling') "
                    "AND worker LIKE 'sarplan-test-%'"
                )
            ).scalar_one()
        if not busy:
            break
        time.sleep(0.2)
    for attempt in range(5):
        try:
            with engine.begin() as conn:
                conn.execute(sa.text("DELETE FROM executions"))  # its reports, cells and alerts cascade
                conn.execute(sa.text("DELETE FROM trials"))
                conn.execute(sa.text("DELETE FROM plans"))
                conn.execute(sa.text("DELETE FROM missions"))
                conn.execute(sa.text("DELETE FROM studies"))
                conn.execute(sa.text("DELETE FROM profiles WHERE NOT builtin"))
                conn.execute(sa.text("DELETE FROM api_keys"))
                conn.execute(sa.text("DELETE FROM tenants WHERE name <> 'default'"))
            return
        except sa.exc.OperationalError:
            if attempt == 4:
                raise
            time.sleep(0.5)


@pytest.fixture
def clean_pg(pg_engine: Engine) -> Iterator[Engine]:
    clear_missions(pg_engine)
    yield pg_engine
    clear_missions(pg_engine)


@pytest.fixture(scope="session")
def redis_url() -> Iterator[str]:
    """The machine's Redis; this run uses only its own queue (removed at the end)."""
    client = redis.Redis.from_url(REDIS_URL, socket_connect_timeout=5)
    client.ping()
    yield REDIS_URL
    client.delete(TEST_QUEUE, *client.keys(f"_kombu.binding*{TEST_QUEUE}*"))
    client.close()


@pytest.fixture(scope="session")
def broker_settings(pg_url: str, redis_url: str) -> Settings:
    return Settings(
        database_url=pg_url,
        broker_url=redis_url,
        task_queue=TEST_QUEUE,
        rate_limit_per_minute=TEST_RATE,
        auth_cache_s=0,
        allowed_hosts=TEST_HOSTS,
    )


# --- a real Celery worker -----------------------------------------------------------------------


@pytest.fixture(scope="session")
def celery_worker(broker_settings: Settings, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """``celery -A workers.celery_app worker`` as a subprocess on the test database and queue,
    with the argv that ``sarplan worker`` execs. Yields the worker's log file."""
    log_path = tmp_path_factory.mktemp("celery") / "worker.log"
    env = {
        **os.environ,
        "SARPLAN_DATABASE_URL": broker_settings.database_url,
        "SARPLAN_BROKER_URL": str(broker_settings.broker_url),
        "SARPLAN_TASK_QUEUE": TEST_QUEUE,
    }
    argv = worker_argv(
        broker_settings, concurrency=2, loglevel="INFO", nodename=f"sarplan-test-{os.getpid()}@%h"
    )
    with log_path.open("wb") as log:
        process = subprocess.Popen(
            [*argv, "--without-gossip"],
            cwd=REPO,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    try:
        deadline = time.monotonic() + 60
        while "ready." not in log_path.read_text(errors="replace"):
            if process.poll() is not None:
                raise RuntimeError(f"the Celery worker exited:\n{log_path.read_text()}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"the Celery worker did not start:\n{log_path.read_text()}")
            time.sleep(0.2)
        yield log_path
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        sys.stderr.write(f"\n--- Celery worker log ({log_path}) kept for inspection ---\n")


@pytest.fixture
def broker_client(broker_settings: Settings, clean_pg: Engine, celery_worker: Path) -> Iterator[TestClient]:
    """The API in broker mode (PostgreSQL + Redis), with the Celery worker running."""
    with TestClient(create_app(broker_settings)) as client:
        yield client


# --- embedded mode ------------------------------------------------------------------------------


@pytest.fixture
def sqlite_url(tmp_path: Path) -> str:
    url = f"sqlite:///{tmp_path / 'sarplan.db'}"
    upgrade(url)
    return url


@pytest.fixture
def embedded_settings(sqlite_url: str) -> Settings:
    # auth_cache_s=0: a key created or revoked by a test counts at once (the cache has its own test).
    return Settings(
        database_url=sqlite_url,
        broker_url=None,
        rate_limit_per_minute=TEST_RATE,
        auth_cache_s=0,
        allowed_hosts=TEST_HOSTS,
    )


@pytest.fixture
def embedded_client(embedded_settings: Settings) -> Iterator[TestClient]:
    """The API in embedded mode: SQLite file, planning threads in-process, no broker."""
    with TestClient(create_app(embedded_settings)) as client:
        yield client
