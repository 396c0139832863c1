"""Concurrent POSTs with one Idempotency-Key on the real PostgreSQL: one mission, one answer."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import sqlalchemy as sa
from sqlalchemy.engine import Engine

from app.config import Settings
from app.db.models import DEFAULT_TENANT
from app.services.missions import Accepted, accept_mission
from tests.conftest import small_scenario
from tests.fakes import Recorder


def test_racing_retries_with_one_key_create_one_mission(clean_pg: Engine, broker_settings: Settings) -> None:
    racers = 8
    barrier = threading.Barrier(racers)
    recorder = Recorder()

    def post(_: int) -> Accepted:
        barrier.wait()
        return accept_mission(
            clean_pg, recorder, broker_settings, DEFAULT_TENANT, small_scenario(), idempotency_key="race-1"
        )

    with ThreadPoolExecutor(max_workers=racers) as pool:
        results = list(pool.map(post, range(racers)))

    ids = {r.record.mission.id for r in results}
    assert len(ids) == 1
    assert sorted(r.replayed for r in results) == [False] + [True] * (racers - 1)
    assert recorder.sent == list(ids)
    with clean_pg.connect() as conn:
        assert conn.execute(sa.text("SELECT count(*) FROM missions")).scalar_one() == 1
