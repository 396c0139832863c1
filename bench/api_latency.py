"""API latency while missions plan, embedded mode (``python -m bench.api_latency``).

Starts ``sarplan serve`` on a fresh SQLite file, POSTs one small mission and waits for it, then
polls that mission's status from 4 client threads for a fixed time twice: once while nothing
plans, once while a 100 x 100-cell mission (9,000 free cells, 600 instants, 40 robots) plans in
the embedded child process. Writes ``bench/results/api_latency.{md,json}``.
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx

from bench.instances import grid_scenario
from tests.faults.procs import ApiServer

RESULTS = Path(__file__).resolve().parent / "results"
POLL_S = 15.0
CLIENTS = 4


def _wait(client: httpx.Client, mission_id: str, statuses: set[str], timeout_s: float) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        body: dict[str, Any] = client.get(f"/missions/{mission_id}").json()
        if body["status"] in statuses:
            return body
        time.sleep(0.2)
    raise RuntimeError(f"mission {mission_id} never reached {statuses}")


def _poll(base: str, mission_id: str, seconds: float) -> dict[str, float]:
    latencies: list[float] = []
    errors = [0]
    lock = threading.Lock()
    stop = time.monotonic() + seconds

    def loop() -> None:
        with httpx.Client(base_url=base, timeout=30) as client:
            while time.monotonic() < stop:
                started = time.perf_counter()
                response = client.get(f"/missions/{mission_id}")
                elapsed = time.perf_counter() - started
                with lock:
                    latencies.append(elapsed)
                    errors[0] += response.status_code != 200

    threads = [threading.Thread(target=loop) for _ in range(CLIENTS)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    latencies.sort()
    return {
        "requests": len(latencies),
        "req_per_s": round(len(latencies) / seconds, 1),
        "p50_ms": round(1000 * statistics.median(latencies), 1),
        "p99_ms": round(1000 * latencies[int(0.99 * (len(latencies) - 1))], 1),
        "errors": errors[0],
    }


def main() -> None:
    workdir = Path(tempfile.mkdtemp(prefix="sarplan-latency-"))
    env = {
        **os.environ,
        "SARPLAN_DATABASE_URL": f"sqlite:///{workdir / 'sarplan.db'}",
        "SARPLAN_LOG_LEVEL": "WARNING",
        # The pollers share one client address; the per-key rate limit is not what is measured.
        "SARPLAN_RATE_LIMIT_PER_MINUTE": "100000000",
    }
    env.pop("SARPLAN_BROKER_URL", None)
    server = ApiServer("serve", env, workdir / "serve.log")
    base = server.base_url
    try:
        server.start()
        with server.client(timeout_s=30) as client:
            small = grid_scenario("small", 5, 5, 10, available=4)
            small_id = client.post("/missions", json=small).json()["id"]
            _wait(client, small_id, {"succeeded"}, 120)
            idle = _poll(base, small_id, POLL_S)

            big = grid_scenario("100x100-10pct", 100, 100, 600, obstacle_fraction=0.1, seed=7, available=40)
            big_id = client.post("/missions", json=big).json()["id"]
            _wait(client, big_id, {"running"}, 120)
            busy = _poll(base, small_id, POLL_S)
            still = client.get(f"/missions/{big_id}").json()["status"]
            done = _wait(client, big_id, {"succeeded", "failed"}, 1800)
    finally:
        server.stop(grace_s=60)
    report = {
        "clients": CLIENTS,
        "poll_s": POLL_S,
        "idle": idle,
        "while_planning": busy,
        "big_mission_status_after_polling": still,
        "big_mission_outcome": done["status"],
        "big_mission_fleet_size": (done.get("result") or {}).get("fleet_size"),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "api_latency.json").write_text(json.dumps(report, indent=2) + "\n")
    rows = [
        "| while | req/s | p50 ms | p99 ms | errors |",
        "| --- | --- | --- | --- | --- |",
        *(
            f"| {label} | {r['req_per_s']} | {r['p50_ms']} | {r['p99_ms']} | {r['errors']} |"
            for label, r in (("nothing plans", idle), ("a 100x100-cell mission plans", busy))
        ),
    ]
    text = (
        "# Status polls in embedded mode\n\n"
        f"{CLIENTS} client threads poll `GET /missions/{{id}}` for {POLL_S:g} s each time; the big "
        f"mission was `{still}` at the end of the second window and ended `{done['status']}`.\n\n"
        + "\n".join(rows)
        + "\n"
    )
    (RESULTS / "api_latency.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
