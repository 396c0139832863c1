"""What the API answers while Redis or PostgreSQL is really down (issue 19, "Outage answers
differ"): one Retry-After, SARPLAN_RETRY_AFTER_S, in every 503 and in every answer about an
unfinished mission; a cancel works while the broker is down (it needs only the database); a
cancel while the database is down is a 503 and is not recorded (README "Outages").

The API and the worker run with SARPLAN_RETRY_AFTER_S=3 (not the default), so that an answer
with a wait of its own shows.
"""

from __future__ import annotations

import time

import pytest

from tests.faults.harness import FINISHED, Harness, long_scenario, quick_scenario
from tests.faults.procs import PgCluster, RedisServer, wait_until

pytestmark = pytest.mark.faults

RETRY_AFTER_S = 3
START_S = 60.0
FLEET = 7  # plans for far longer than the outage and the cancel take


def _problem(response: object, status: int, problem: str | None = None) -> str:
    """The Retry-After of a problem+json answer with ``status`` (and ``problem`` type)."""
    code = getattr(response, "status_code", None)
    text = getattr(response, "text", "")
    assert code == status, f"{code}: {text}"
    headers = response.headers  # type: ignore[attr-defined]
    assert headers["content-type"].startswith("application/problem+json"), text
    if problem is not None:
        assert response.json()["type"] == f"urn:sarplan:problem:{problem}", text  # type: ignore[attr-defined]
    return str(headers.get("retry-after"))


def test_while_redis_is_down_cancels_work_and_every_wait_is_the_same(
    own_harness: Harness, own_servers: tuple[PgCluster, RedisServer]
) -> None:
    harness = own_harness
    _, server = own_servers
    _, api = harness.start_with_api("w1", concurrency=1, RETRY_AFTER_S=RETRY_AFTER_S)
    client = harness.client(api)
    running = harness.submit(api, long_scenario("running", fleet=FLEET))
    harness.wait_running(running, timeout_s=START_S, min_trials=1)
    queued = harness.submit(api, quick_scenario("queued"))  # the only child is busy
    assert harness.ledger.status(queued) == "queued"

    server.kill()
    waits: dict[str, str | None] = {}
    canceled = client.post(f"/missions/{queued}/cancel")
    assert canceled.status_code == 202, canceled.text
    assert canceled.json()["status"] == "canceled"
    canceling = client.post(f"/missions/{running}/cancel")
    assert canceling.status_code == 202, canceling.text
    assert canceling.json()["status"] in ("canceling", "canceled"), canceling.text
    waits["202 cancel of a running mission"] = canceling.headers.get("retry-after")
    # The API trusts a successful broker ping for a second: past that, it knows.
    readyz = wait_until(
        lambda: (r := client.get("/readyz")).status_code == 503 and r,
        timeout_s=30,
        message="/readyz to see the broker down",
    )
    waits["/readyz"] = _problem(readyz, 503)
    posted = client.post("/missions", json=quick_scenario("posted-while-redis-is-down"))
    waits["POST /missions"] = _problem(posted, 503, "broker-unavailable")

    # The running mission stops while the broker is still down: its cancel went through the
    # database, which its heartbeat reads.
    ended = harness.wait_status(running, FINISHED, timeout_s=60, what="the canceled running mission")
    assert ended[running]["status"] == "canceled", ended
    assert waits == dict.fromkeys(waits, str(RETRY_AFTER_S)), waits

    server.restart()
    assert harness.ledger.status(queued) == "canceled"
    assert harness.ledger.attempts(queued) == [], "a mission canceled while queued never ran"
    harness.check_ledger()


def test_while_postgres_is_down_a_cancel_is_a_503_that_is_not_recorded(
    own_harness: Harness, own_servers: tuple[PgCluster, RedisServer]
) -> None:
    harness = own_harness
    cluster, _ = own_servers
    _, api = harness.start_with_api("w1", concurrency=1, RETRY_AFTER_S=RETRY_AFTER_S)
    client = harness.client(api)
    mission_id = harness.submit(api, long_scenario("running", fleet=FLEET))
    harness.wait_running(mission_id, timeout_s=START_S, min_trials=1)
    waits = {"200 of a running mission": client.get(f"/missions/{mission_id}").headers.get("retry-after")}

    cluster.stop()
    try:
        down = "database-unavailable"
        waits["cancel"] = _problem(client.post(f"/missions/{mission_id}/cancel"), 503, down)
        waits["GET the mission"] = _problem(client.get(f"/missions/{mission_id}"), 503, down)
        waits["POST /missions"] = _problem(
            client.post("/missions", json=quick_scenario("posted-during-the-outage")), 503
        )
        waits["/readyz"] = _problem(client.get("/readyz"), 503)
        time.sleep(2.0)
    finally:
        cluster.start()
    assert waits == dict.fromkeys(waits, str(RETRY_AFTER_S)), waits

    # Nothing of the cancel was kept: the mission plans on and succeeds with its one attempt.
    done = harness.wait_status(mission_id, FINISHED, timeout_s=240)
    assert done[mission_id]["status"] == "succeeded", done
    assert [a["outcome"] for a in harness.ledger.attempts(mission_id)] == ["succeeded"]
    harness.check_ledger()
