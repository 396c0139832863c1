"""The fault suite's own machinery: its servers and processes start, stop, die and come back
as the fault tests need, and a mission goes through them (broker and embedded mode)."""

from __future__ import annotations

import psycopg
import pytest
import redis

from tests.faults.harness import FINISHED, Harness, quick_scenario
from tests.faults.procs import PgCluster, RedisServer, wait_until

pytestmark = pytest.mark.faults


def test_private_servers_die_and_come_back(own_servers: tuple[PgCluster, RedisServer]) -> None:
    cluster, server = own_servers
    assert cluster.port != 5432 and server.port != 6379

    client = server.client()
    client.set("k", "v")
    port = server.port
    server.kill()
    with pytest.raises(redis.ConnectionError):
        client.ping()
    server.restart()
    assert server.port == port
    assert client.get("k") is None, "a restarted Redis must start empty (no persistence)"
    client.close()

    url = cluster.new_database("probe")
    conninfo = f"host=127.0.0.1 port={cluster.port} user=postgres dbname=probe"
    with psycopg.connect(conninfo, connect_timeout=3) as conn:
        conn.execute("CREATE TABLE t (x int)")
        conn.execute("INSERT INTO t VALUES (1)")
    cluster.stop()
    assert not cluster.running()
    with pytest.raises(psycopg.OperationalError):
        psycopg.connect(conninfo, connect_timeout=3)
    cluster.start()
    with psycopg.connect(conninfo, connect_timeout=3) as conn:
        assert conn.execute("SELECT x FROM t").fetchone() == (1,)
    assert url.endswith(f":{cluster.port}/probe")


def test_a_mission_goes_through_worker_and_api_processes(harness: Harness) -> None:
    (worker,), api = harness.start_with_api("w1", concurrency=2)
    assert len(worker.pool_children()) == 2

    mission_id = harness.submit(api, quick_scenario())
    harness.wait_status(mission_id, FINISHED, timeout_s=60)
    body = harness.client(api).get(f"/missions/{mission_id}").json()
    assert body["status"] == "succeeded", body
    assert harness.ledger.plan_count(mission_id) == 1

    # kill -9 of the whole worker: main process and pool children all go.
    pids = worker.group_pids()
    assert len(pids) >= 3
    worker.kill()
    wait_until(lambda: not worker.group_pids(), timeout_s=10, message="the killed worker's processes to go")


def test_a_mission_goes_through_an_embedded_api_process(embedded_harness: Harness) -> None:
    api = embedded_harness.start_api("embedded", embedded=True)
    mission_id = embedded_harness.submit(api, quick_scenario())
    done = embedded_harness.wait_status(mission_id, FINISHED, timeout_s=60)
    assert done[mission_id]["status"] == "succeeded", done
    assert embedded_harness.ledger.plan_count(mission_id) == 1
