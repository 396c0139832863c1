"""``sarplan serve`` with several API processes (``--workers`` / ``SARPLAN_API_WORKERS``): they
share one port in broker mode and answer as one service; SIGTERM stops them all; one killed
takes the others down and the service exits with an error (for its supervisor to restart it
whole); embedded mode refuses more than one, naming why."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import psutil
import pytest
import sqlalchemy as sa

from tests.conftest import PG_URL, drop_database, recreate_database
from tests.faults.procs import REPO, ApiServer, RedisServer, clean_env, wait_until


def _children(api: ApiServer) -> list[int]:
    assert api.process is not None
    return [p.pid for p in psutil.Process(api.process.pid).children()]


def _gone(pids: list[int]) -> bool:
    """None of ``pids`` runs (a zombie waiting for its parent counts as gone)."""
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                return False
        except psutil.NoSuchProcess:
            continue
    return True


def _exit_code(api: ApiServer, timeout_s: float) -> int:
    assert api.process is not None
    return api.process.wait(timeout=timeout_s)


@pytest.fixture
def broker_env(tmp_path: Path) -> Iterator[dict[str, str]]:
    url = sa.engine.make_url(PG_URL)
    own = url.set(database=f"{url.database}_workers").render_as_string(hide_password=False)
    recreate_database(own)
    redis = RedisServer(tmp_path / "redis").start()
    try:
        yield clean_env(
            {
                "SARPLAN_DATABASE_URL": own,
                "SARPLAN_BROKER_URL": redis.url(),
                "SARPLAN_API_WORKERS": "2",
                "SARPLAN_LOG_LEVEL": "WARNING",
            }
        )
    finally:
        redis.stop()
        drop_database(own)


def test_two_api_processes_serve_one_port_and_stop_together(
    broker_env: dict[str, str], tmp_path: Path
) -> None:
    api = ApiServer("workers", broker_env, tmp_path / "api.log")
    api.start()
    try:
        assert api.process is not None
        children = _children(api)
        assert len(children) == 2, api.log_tail()
        # Each listens on the one port; many connections, each answered.
        for pid in children:
            ports = {
                c.laddr.port for c in psutil.Process(pid).net_connections() if c.status == psutil.CONN_LISTEN
            }
            assert ports == {api.port}
        for _ in range(40):
            with httpx.Client(base_url=api.base_url, timeout=10) as client:
                assert client.get("/healthz").status_code == 200
        os.kill(api.process.pid, signal.SIGTERM)
        assert _exit_code(api, 60) == 0, api.log_tail()
        wait_until(lambda: _gone(children), timeout_s=30)
    finally:
        api.stop()


def test_one_api_process_killed_stops_the_service_with_an_error(
    broker_env: dict[str, str], tmp_path: Path
) -> None:
    api = ApiServer("workers-kill", broker_env, tmp_path / "api.log")
    api.start()
    try:
        first, second = _children(api)
        os.kill(first, signal.SIGKILL)
        assert _exit_code(api, 60) == 1, api.log_tail()
        wait_until(lambda: _gone([second]), timeout_s=30)
    finally:
        api.stop()


def test_embedded_mode_refuses_more_than_one_api_process(tmp_path: Path) -> None:
    env = clean_env({"SARPLAN_DATABASE_URL": f"sqlite:///{tmp_path / 'sarplan.db'}"})
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "serve", "--port", "0", "--workers", "2"],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "2 API processes need a broker (SARPLAN_BROKER_URL)" in done.stderr
