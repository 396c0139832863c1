"""Deliveries and cancels (issue 7, faults 7 and 8): the same mission delivered many times is
planned once; a cancel mid-solve ends the mission within its bound and leaves the worker free;
a cancel of a mission whose worker died ends it within lease + reconcile + slack."""

from __future__ import annotations

import signal
import time

import psutil
import pytest

from tests.faults.harness import FINISHED, SLACK_S, Harness, long_scenario, quick_scenario
from tests.faults.procs import wait_until, worker_node

pytestmark = pytest.mark.faults

START_S = 60.0
FINISH_S = 180.0


def _drained(harness: Harness) -> bool:
    """Nothing waits in the test's queue and no delivery is unacknowledged."""
    assert harness.broker_url is not None
    import redis

    client = redis.Redis.from_url(harness.broker_url, socket_connect_timeout=2)
    try:
        return int(client.llen(harness.queue)) == 0 and int(client.hlen("unacked")) == 0
    finally:
        client.close()


def test_a_mission_delivered_six_times_is_planned_once(harness: Harness) -> None:
    """Two missions are posted while no worker runs (one delivery each), then each is sent 5
    more times by name; two workers of two children each start and race for the 12 messages.
    Each mission has exactly one attempt and one plan. 5 more deliveries after they succeeded,
    and one more while a long one runs, change nothing."""
    api = harness.start_api("api")
    quick = harness.submit(api, quick_scenario("six-deliveries-quick"))
    long = harness.submit(api, long_scenario("six-deliveries-long"))
    for mission_id in (quick, long):
        harness.send_deliveries(mission_id, 5)
    harness.start_workers("w1", "w2", concurrency=2)

    harness.wait_running(long, timeout_s=START_S)
    harness.send_deliveries(long, 5)  # while it runs
    done = harness.wait_status([quick, long], FINISHED, timeout_s=FINISH_S)
    assert {row["status"] for row in done.values()} == {"succeeded"}, done
    harness.send_deliveries(quick, 5)  # after it finished
    harness.send_deliveries(long, 5)
    wait_until(lambda: _drained(harness), timeout_s=60, message="every delivery to be consumed")

    for mission_id in (quick, long):
        attempts = harness.ledger.attempts(mission_id)
        assert [a["outcome"] for a in attempts] == ["succeeded"], attempts
        assert harness.ledger.plan_count(mission_id) == 1
        assert harness.mission(mission_id)["attempt"] == 1
    harness.check_ledger()


def test_cancel_mid_solve_and_cancel_of_an_orphan(harness: Harness) -> None:
    """A cancel while a mission solves ends it ``canceled`` within heartbeat poll + slack; the
    child that ran it is not killed and plans the next mission. A cancel of a mission whose
    child was killed (an orphan) ends it ``canceled`` within lease + reconcile + slack."""
    bounds = harness.bounds
    (worker,), api = harness.start_with_api("w1", concurrency=1)
    client = harness.client(api)

    solving = harness.submit(api, long_scenario("cancel-mid-solve", fleet=12))
    harness.wait_running(solving, timeout_s=START_S, min_trials=5)
    pid = harness.mission_pid(solving)
    response = client.post(f"/missions/{solving}/cancel")
    asked = time.monotonic()
    assert response.status_code == 202, response.text
    assert response.json()["status"] in ("canceling", "canceled"), response.json()
    live_bound = 1.0 + SLACK_S  # the heartbeat thread looks every second
    harness.wait_status(solving, FINISHED, timeout_s=live_bound, what="the canceled mission")
    assert harness.mission(solving)["status"] == "canceled"
    assert time.monotonic() - asked <= live_bound
    assert psutil.pid_exists(pid) and pid in worker.pool_children(), "a cancel does not kill the child"

    after = harness.submit(api, quick_scenario("after-cancel"))
    done = harness.wait_status(after, FINISHED, timeout_s=30, what="the next mission on the freed worker")
    assert done[after]["status"] == "succeeded", done
    assert worker_node(done[after]["worker"]) == worker.nodename

    orphan = harness.submit(api, long_scenario("cancel-orphan", fleet=12))
    harness.wait_running(orphan, timeout_s=START_S, min_trials=5)
    harness.signal_mission_process(orphan, signal.SIGKILL)
    response = client.post(f"/missions/{orphan}/cancel")
    asked = time.monotonic()
    assert response.status_code == 202, response.text
    harness.wait_status(orphan, FINISHED, timeout_s=bounds.orphan_cancel_s, what="the canceled orphan")
    row = harness.mission(orphan)
    assert row["status"] == "canceled", row
    assert time.monotonic() - asked <= bounds.orphan_cancel_s
    assert harness.ledger.plan_count(orphan) == 0
    harness.check_ledger()
