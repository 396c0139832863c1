"""PostgreSQL stopped for 30 s while missions run and more are queued (issue 7, fault 6).

No mission fails because of the outage: the workers wait it out (SARPLAN_DB_RETRY_S 120 s), the
running missions keep their single attempt (no lease is expired for an outage: a reconciler
expires leases only after reaching the database for two heartbeat intervals), and everything
succeeds once PostgreSQL is back. Meanwhile the API answers every mission request with 503
application/problem+json and Retry-After, while /healthz stays up.
"""

from __future__ import annotations

import time

import pytest

from tests.faults.harness import FINISHED, Harness, long_scenario, quick_scenario
from tests.faults.procs import PgCluster, RedisServer

pytestmark = pytest.mark.faults

OUTAGE_S = 30.0


def test_postgres_stopped_for_30_s_fails_no_mission(
    own_harness: Harness, own_servers: tuple[PgCluster, RedisServer]
) -> None:
    harness = own_harness
    cluster, _ = own_servers
    _, api = harness.start_with_api("w1", concurrency=2)
    client = harness.client(api)

    running = [harness.submit(api, long_scenario(f"running-{i}")) for i in range(2)]
    for mission_id in running:
        harness.wait_running(mission_id, timeout_s=60, min_trials=5)
    queued = [harness.submit(api, quick_scenario(f"queued-{i}")) for i in range(2)]

    cluster.stop()
    down = time.monotonic()
    probes: list[tuple[str, int, str, str | None, str]] = []
    while time.monotonic() - down < OUTAGE_S:
        for method, path, body in (
            ("GET", f"/missions/{running[0]}", None),
            ("GET", "/missions", None),
            ("POST", "/missions", quick_scenario("posted-during-the-outage")),
            ("GET", "/readyz", None),
        ):
            response = client.request(method, path, json=body)
            probes.append(
                (
                    f"{method} {path}",
                    response.status_code,
                    response.headers.get("content-type", ""),
                    response.headers.get("retry-after"),
                    response.text[:300],
                )
            )
        assert client.get("/healthz").status_code == 200, "liveness does not depend on the database"
        time.sleep(1.0)
    cluster.start()

    bad = [p for p in probes if p[1] != 503 or not p[2].startswith("application/problem+json") or not p[3]]
    assert not bad, (
        "during the outage every mission call is a 503 problem+json with Retry-After:\n"
        + "\n".join(map(str, bad))
    )

    done = harness.wait_status([*running, *queued], FINISHED, timeout_s=240)
    statuses = {k: (v["status"], v.get("error")) for k, v in done.items()}
    assert {row["status"] for row in done.values()} == {"succeeded"}, statuses
    for mission_id in running:
        outcomes = [a["outcome"] for a in harness.ledger.attempts(mission_id)]
        assert outcomes == ["succeeded"], f"the outage cost a running mission its attempt: {outcomes}"
    harness.check_ledger()
