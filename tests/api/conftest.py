"""Fixtures of the API tests that need a real server process."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.faults.procs import ApiServer, clean_env


def _serve(tmp_path: Path, **extra: str) -> Iterator[ApiServer]:
    env = clean_env(
        {
            "SARPLAN_DATABASE_URL": f"sqlite:///{tmp_path / 'sarplan.db'}",
            "SARPLAN_STREAM_HEARTBEAT_S": "0.5",
            "SARPLAN_STREAM_STATE_S": "3600",
            "SARPLAN_STREAM_MAX_PER_KEY": "2",
            **extra,
        }
    )
    api = ApiServer("api", env, tmp_path / "api.log")
    api.start()
    try:
        yield api
    finally:
        api.stop()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[ApiServer]:
    """``sarplan serve`` embedded on a SQLite file of its own, with quick stream heartbeats."""
    yield from _serve(tmp_path)


@pytest.fixture
def patient_server(tmp_path: Path) -> Iterator[ApiServer]:
    """The same, where no robot falls silent by time alone (only a connection message says so):
    an exercise at 50 times real time turns a second of delay into 50 s."""
    yield from _serve(tmp_path, SARPLAN_EXECUTION_SILENT_AFTER_S="1000000")
