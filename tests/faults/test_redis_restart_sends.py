"""Redis restarted empty while a worker plans a mission and another waits (issue 19, section 4).

The queued mission's message is gone with Redis, so a reconciler sends it once more. The worker,
busy with its one planning process, must not reserve that message (Celery's reduced prefetch
after a reconnect used to let it take one more than it can run, which the reconciler could not
see, so it sent the mission again at every requeue interval). The sends are counted from the
"sent mission ... to the broker" lines every sending process logs, over several requeue
intervals while the long mission still plans (until the test cancels it); the waiting one then
succeeds exactly once, and the outage is one WARNING line in the worker's log, never an ERROR
with a traceback.
"""

from __future__ import annotations

import re
import time

import pytest

from tests.faults.harness import FINISHED, UNLIMITED_PLANNING, Harness, presolve_scenario, quick_scenario
from tests.faults.procs import PgCluster, RedisServer, wait_until

pytestmark = pytest.mark.faults

OUTAGE_S = 3.0
INTERVALS = 4  # requeue intervals watched after Redis came back


def _sends(harness: Harness, mission_id: str) -> int:
    """How many times any process of the test sent ``mission_id`` to the broker."""
    pattern = re.compile(rf"sent mission {re.escape(mission_id)} to the broker")
    total = 0
    for process in harness.processes:
        if process.log.exists():
            total += len(pattern.findall(process.log.read_text(errors="replace")))
    return total


def test_a_redis_restart_costs_one_send_per_lost_message(
    own_harness: Harness, own_servers: tuple[PgCluster, RedisServer]
) -> None:
    harness = own_harness
    _, server = own_servers
    bounds = harness.bounds
    # The first mission keeps the worker's one planning process busy until the test cancels it
    # (a MILP whose build and presolve take minutes, with no time limit to end it), so the watch
    # below does not depend on how fast this machine plans.
    (worker,), api = harness.start_with_api("w1", concurrency=1, **UNLIMITED_PLANNING)

    running = harness.submit(api, presolve_scenario())
    harness.wait_running(running, timeout_s=60)
    queued = harness.submit(api, quick_scenario("queued-through-the-restart"))
    client = server.client()
    # At least its message: a reconciler that looked while the first mission's message was on its
    # way from the queue to the worker may have sent one more, which is harmless.
    wait_until(lambda: client.llen(harness.queue) >= 1, timeout_s=10, message="the queued message in Redis")
    client.close()
    assert _sends(harness, queued) == 1
    log_before = worker.log.stat().st_size

    server.kill()
    time.sleep(OUTAGE_S)
    server.restart()

    # Sent again once the reconciler finds its message gone (requeue_after + reconcile + slack).
    wait_until(
        lambda: _sends(harness, queued) >= 2,
        timeout_s=bounds.lost_message_s,
        message=lambda: f"the lost message of {queued} to be sent again:\n{harness.logs(40)}",
    )
    watched_until = time.monotonic() + INTERVALS * (bounds.requeue_after_s + bounds.reconcile_s)
    while time.monotonic() < watched_until:
        assert harness.ledger.status(running) == "running", harness.mission(running)
        time.sleep(0.5)
    assert _sends(harness, queued) == 2, (
        f"mission {queued} was sent {_sends(harness, queued)} times (once at its POST, once after "
        f"the restart expected):\n{harness.logs(60)}"
    )

    assert harness.client(api).post(f"/missions/{running}/cancel").status_code == 202
    done = harness.wait_status([running, queued], FINISHED, timeout_s=300)
    assert {mission_id: row["status"] for mission_id, row in done.items()} == {
        running: "canceled",
        queued: "succeeded",
    }, done
    for mission_id, outcome in ((running, "canceled"), (queued, "succeeded")):
        assert [a["outcome"] for a in harness.ledger.attempts(mission_id)] == [outcome]
    harness.check_ledger()

    with worker.log.open("rb") as log:
        log.seek(log_before)
        outage = log.read().decode(errors="replace")
    assert "Traceback" not in outage, f"the outage was logged with a traceback:\n{outage}"
    assert not re.search(r"\bERROR\b", outage), f"the outage was logged as an ERROR:\n{outage}"
    assert re.search(r"\bWARNING\b.*(broker|Redis)", outage), f"no WARNING for the outage:\n{outage}"
