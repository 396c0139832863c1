"""Fixtures of the fault suite: a private PostgreSQL cluster and a private Redis per module (a
fresh database and queue per test), and a :class:`Harness` per test that starts workers and
APIs and stops all of them at teardown. Tests that kill Redis or PostgreSQL get their own.

The machine's shared PostgreSQL and Redis are never used here, let alone stopped or flushed.
"""

from __future__ import annotations

import re
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.faults.harness import Harness
from tests.faults.procs import PgCluster, RedisServer, kill_everything


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[Any]) -> Any:
    report = yield
    setattr(item, f"rep_{report.when}", report)
    return report


def _failed(request: pytest.FixtureRequest) -> bool:
    report = getattr(request.node, "rep_call", None)
    return report is None or report.failed


@pytest.fixture(scope="module")
def pg_cluster() -> Iterator[PgCluster]:
    cluster = PgCluster().start()
    try:
        yield cluster
    finally:
        cluster.destroy()


@pytest.fixture(scope="module")
def redis_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RedisServer]:
    server = RedisServer(tmp_path_factory.mktemp("redis")).start()
    try:
        yield server
    finally:
        server.stop()


def _queue_name(request: pytest.FixtureRequest) -> str:
    return "faults-" + re.sub(r"[^a-z0-9]+", "-", request.node.name.lower())[:40] + "-" + uuid.uuid4().hex[:6]


@pytest.fixture
def harness(
    request: pytest.FixtureRequest, tmp_path: Path, pg_cluster: PgCluster, redis_server: RedisServer
) -> Iterator[Harness]:
    """Broker mode on the module's cluster and Redis: a fresh database, a queue of its own."""
    redis_server.client().flushdb()
    world = Harness(
        tmp_path,
        database_url=pg_cluster.new_database(),
        broker_url=redis_server.url(),
        queue=_queue_name(request),
    )
    yield from _run(request, world)


@pytest.fixture
def own_servers(tmp_path: Path) -> Iterator[tuple[PgCluster, RedisServer]]:
    """A PostgreSQL cluster and a Redis of this test alone, which it may stop or kill."""
    cluster = PgCluster()
    server = RedisServer(tmp_path / "redis")
    try:
        cluster.start()
        server.start()
        yield cluster, server
    finally:
        server.stop()
        cluster.destroy()


@pytest.fixture
def own_harness(
    request: pytest.FixtureRequest, tmp_path: Path, own_servers: tuple[PgCluster, RedisServer]
) -> Iterator[Harness]:
    cluster, server = own_servers
    world = Harness(
        tmp_path / "world",
        database_url=cluster.new_database(),
        broker_url=server.url(),
        queue=_queue_name(request),
    )
    yield from _run(request, world)


@pytest.fixture
def embedded_harness(request: pytest.FixtureRequest, tmp_path: Path, sqlite_url: str) -> Iterator[Harness]:
    """Embedded mode: a SQLite file in tmp, migrated (tests/conftest.py ``sqlite_url``), no broker."""
    world = Harness(tmp_path / "world", database_url=sqlite_url, broker_url=None, queue="unused")
    yield from _run(request, world)


def _run(request: pytest.FixtureRequest, world: Harness) -> Iterator[Harness]:
    world.dir.mkdir(parents=True, exist_ok=True)
    try:
        yield world
    finally:
        if _failed(request):
            sys.stderr.write(f"\n=== logs of the processes of {request.node.name} ===\n{world.logs()}\n")
        world.close()


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    kill_everything()
