"""One tenant cannot hold every planner (issue 19, section 3), in broker and in embedded mode.

With no planner running, tenant alpha queues four missions and then tenant bravo one. One
planning process (a Celery worker of concurrency 1, or an embedded ``sarplan serve`` with one
child) then starts and plans them one at a time. The claim order in ``mission_attempts`` says
whether bravo waited for alpha's whole queue (first in, first out) or was served second (the
fair share of app/db/fair_share.py). Each mission is planned exactly once either way.
"""

from __future__ import annotations

from typing import Any

import pytest

from app.config import Settings
from app.db import repository as repo
from app.db.engine import make_engine, session_scope
from app.db.models import utcnow
from app.services.missions import accept_mission
from app.services.queue import CeleryDispatcher, Dispatcher
from tests.fakes import Recorder
from tests.faults.harness import FINISHED, Harness, quick_scenario
from tests.faults.procs import ApiServer

pytestmark = pytest.mark.faults


def _queue_missions(harness: Harness, dispatcher: Dispatcher) -> tuple[list[str], list[str]]:
    """alpha's four missions, then bravo's one, accepted as POST /missions does; their ids."""
    settings = Settings(
        database_url=harness.database_url, broker_url=harness.broker_url, task_queue=harness.queue
    )
    engine = make_engine(harness.database_url)
    try:
        with session_scope(engine) as session:
            for tenant in ("alpha", "bravo"):
                repo.ensure_tenant(session, tenant, now=utcnow())

        def accept(tenant: str, name: str) -> str:
            body: dict[str, Any] = quick_scenario(name)
            accepted = accept_mission(engine, dispatcher, settings, tenant, body, idempotency_key=None)
            mission_id = accepted.record.mission.id
            harness.submitted.append(mission_id)
            return mission_id

        alpha = [accept("alpha", f"alpha-{i}") for i in range(1, 5)]
        bravo = [accept("bravo", "bravo-1")]
    finally:
        engine.dispose()
    return alpha, bravo


def _claim_order(harness: Harness) -> list[str]:
    rows = harness.ledger._rows("SELECT mission_id FROM mission_attempts ORDER BY claimed_at, id")
    return [row["mission_id"] for row in rows]


def _check(harness: Harness, alpha: list[str], bravo: list[str]) -> None:
    done = harness.wait_status([*alpha, *bravo], FINISHED, timeout_s=240)
    assert {row["status"] for row in done.values()} == {"succeeded"}, done
    order = _claim_order(harness)
    assert order == [alpha[0], bravo[0], *alpha[1:]], (
        f"claim order {['alpha-' + str(alpha.index(m) + 1) if m in alpha else 'bravo' for m in order]}"
    )
    harness.check_ledger()


def test_broker_mode_serves_the_small_tenant_second(harness: Harness) -> None:
    settings = Settings(
        database_url=harness.database_url, broker_url=harness.broker_url, task_queue=harness.queue
    )
    sender = CeleryDispatcher(settings)
    try:
        alpha, bravo = _queue_missions(harness, sender)
    finally:
        sender.close()
    harness.start_worker("w1", concurrency=1)
    _check(harness, alpha, bravo)


def test_embedded_mode_serves_the_small_tenant_second(embedded_harness: Harness) -> None:
    """The missions are stored while no embedded process runs (their sends went nowhere); the
    service's first reconciler round sends them to its one planning child at once."""
    harness = embedded_harness
    alpha, bravo = _queue_missions(harness, Recorder())
    api = ApiServer("api", harness.env(embedded=True, EMBEDDED_WORKERS=1), harness.dir / "api.log")
    harness.processes.append(api)
    api.start()
    _check(harness, alpha, bravo)
