"""Field reports through a PostgreSQL outage and an API restart (issue 21).

Two robots post one report each per step without pause, and resend a report until it is
stored: after a 503 (which must carry Retry-After and be problem+json), or after the connection
failed (the API was killed). Meanwhile PostgreSQL is stopped for 10 s, and later the API is
killed with SIGKILL and started again. At the end every report sent is stored exactly once: no
gap, no double (a resend of a report whose answer was lost is a duplicate), each robot's in time
order, and the execution's count agrees.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import httpx
import pytest

from tests.faults.harness import FINISHED, Harness, quick_scenario
from tests.faults.procs import ApiServer, PgCluster, RedisServer

pytestmark = pytest.mark.faults

OUTAGE_S = 10.0
STEPS = 400


class Robot(threading.Thread):
    """Posts report 1..STEPS, each until it is stored; records the answers it saw."""

    def __init__(self, api: ApiServer, eid: str, robot: dict[str, Any]) -> None:
        super().__init__(daemon=True)
        self.api, self.eid, self.robot = api, eid, robot
        self.answers: list[tuple[int, str, str | None]] = []
        self.failures = 0
        self.done = threading.Event()

    def run(self) -> None:
        start = self.robot["path"][0]
        with httpx.Client(base_url=self.api.base_url, timeout=10) as client:
            for seq in range(1, STEPS + 1):
                body = {
                    "reports": [
                        {
                            "robot_id": self.robot["robot_id"],
                            "seq": seq,
                            "t_s": seq * 0.01,
                            "x_m": start["x_m"],
                            "y_m": start["y_m"],
                            "battery": {"percent": 90},
                            "state": "exploring",
                        }
                    ]
                }
                while True:
                    try:
                        response = client.post(f"/executions/{self.eid}/reports", json=body)
                    except httpx.TransportError:
                        self.failures += 1
                        time.sleep(0.2)
                        continue
                    if response.status_code == 503:
                        self.answers.append(
                            (
                                503,
                                response.headers.get("content-type", ""),
                                response.headers.get("retry-after"),
                            )
                        )
                        time.sleep(0.5)
                        continue
                    assert response.status_code == 200, response.text
                    answer = response.json()
                    assert answer["stored"] + answer["duplicates"] == 1, answer
                    break
                time.sleep(0.05)
        self.done.set()


def test_reports_survive_a_database_outage_and_an_api_restart(
    own_harness: Harness, own_servers: tuple[PgCluster, RedisServer]
) -> None:
    harness = own_harness
    cluster, _ = own_servers
    _, api = harness.start_with_api("w1")
    client = harness.client(api)
    mission_id = harness.submit(api, quick_scenario("executed"))
    assert harness.wait_status([mission_id], FINISHED, timeout_s=120)[mission_id]["status"] == "succeeded"
    plan = client.get(f"/missions/{mission_id}/plan").json()
    started = client.post(f"/missions/{mission_id}/executions", json={"started_at": "2026-01-01T00:00:00Z"})
    assert started.status_code == 201, started.text
    eid = started.json()["id"]
    robots = [Robot(api, eid, r) for r in plan["robots"][:2]]
    for robot in robots:
        robot.start()
    time.sleep(2)
    cluster.stop()
    time.sleep(OUTAGE_S)
    cluster.start()
    time.sleep(3)
    api.kill()
    api.start()
    for robot in robots:
        assert robot.done.wait(timeout=300), "a robot never got all its reports stored"
    unavailable = [a for robot in robots for a in robot.answers]
    assert unavailable, "the outage was never seen: the test did not test it"
    assert all(ct.startswith("application/problem+json") and retry for _, ct, retry in unavailable), (
        unavailable
    )
    assert sum(r.failures for r in robots) > 0, "the API restart was never seen"
    for robot in robots:
        listed = client.get(
            f"/executions/{eid}/reports", params={"robot": robot.robot["robot_id"], "limit": 5000}
        ).json()["items"]
        assert [r["seq"] for r in listed] == list(range(1, STEPS + 1))
    assert client.get(f"/executions/{eid}").json()["report_count"] == STEPS * len(robots)
