"""Redis killed with missions queued and running, and started again empty (issue 7, fault 5).

The running missions go on (the database, not the broker, is their record); the queued ones
lost their messages and are sent again by a reconciler within requeue_after + reconcile + slack
of Redis coming back; everything succeeds exactly once. A POST while Redis is down is either
accepted (and planned later) or refused with 503 problem+json and Retry-After.
"""

from __future__ import annotations

import time
from datetime import UTC, datetime

import pytest

from tests.faults.harness import FINISHED, Harness, Sample, long_scenario, quick_scenario
from tests.faults.procs import PgCluster, RedisServer, as_utc, wait_until

pytestmark = pytest.mark.faults

OUTAGE_S = 3.0


def test_redis_killed_and_restarted_empty_loses_no_mission(
    own_harness: Harness, own_servers: tuple[PgCluster, RedisServer]
) -> None:
    harness = own_harness
    _, server = own_servers
    bounds = harness.bounds
    _, api = harness.start_with_api("w1", concurrency=1)
    client = harness.client(api)

    running = [harness.submit(api, long_scenario("running"))]
    for mission_id in running:
        harness.wait_running(mission_id, timeout_s=60, min_trials=1)
    queued = [harness.submit(api, quick_scenario(f"queued-{i}")) for i in range(3)]
    redis_client = server.client()
    wait_until(
        lambda: redis_client.llen(harness.queue) == len(queued),
        timeout_s=10,
        message="the queued missions' messages to wait in Redis",
    )
    redis_client.close()
    assert {harness.ledger.status(m) for m in queued} == {"queued"}
    timeline = harness.watch(*running, *queued)

    server.kill()
    during = []
    response = client.post("/missions", json=quick_scenario("posted-while-redis-is-down"))
    if response.status_code == 202:
        during.append(response.json()["id"])
        harness.submitted.append(during[-1])
    else:
        assert response.status_code == 503, response.text
        assert response.headers["content-type"].startswith("application/problem+json")
        assert "retry-after" in response.headers
    time.sleep(OUTAGE_S)
    server.restart()
    up = time.monotonic()
    up_wall = datetime.now(UTC)
    for mission_id in during:
        timeline.add(mission_id)

    lost = [*queued, *during]

    def resent(sample: Sample) -> bool:
        sent = as_utc(sample.enqueued_at)
        return sample.status != "queued" or (sent is not None and sent >= up_wall)

    for mission_id in lost:
        timeline.wait_first(
            mission_id,
            after=up,
            where=resent,
            within_s=bounds.lost_message_s,
            what=f"mission {mission_id} sent again after Redis came back",
        )
    done = harness.wait_status([*running, *lost], FINISHED, timeout_s=180)
    assert {row["status"] for row in done.values()} == {"succeeded"}, {
        k: v["status"] for k, v in done.items()
    }
    for mission_id in running:
        outcomes = [a["outcome"] for a in harness.ledger.attempts(mission_id)]
        assert outcomes == ["succeeded"], f"a broker outage cost a running mission its attempt: {outcomes}"
    harness.check_ledger()
