"""Report ingestion under load (issue 21): 100 robots reporting once a second, against one
``sarplan serve`` on this 2-core machine.

    python -m bench.execution_load [--robots 100] [--seconds 60] [--mode embedded|broker]
                                   [--shape per-robot|gateway] [--api-processes N]
                                   [--warm-up-s S]

The mission is a 100 x 10-cell strip with launch points along its south edge and a short TRT,
so that its fewest robots are more than ``--robots`` (the first ``--robots`` of them report;
``SARPLAN_MAX_FLEET_SIZE`` is raised to 200 for it).
Shape ``per-robot``: each robot is a thread that posts ``{"reports": [one report]}`` every
second of wall time (its position and charge as planned), with its own key. Shape
``gateway``: one client posts all the robots' reports of each second as one batch, as
``sarplan bridge mqtt`` does with what arrived while it sent the last batch. In both, a 429 or
503 is resent after its Retry-After (reports are idempotent). The run checks that every report
sent was stored (the execution's ``report_count`` and ``GET /reports``) and writes the latency
percentiles, the rate kept and the errors to ``bench/results/execution_load.{md,json}``.

``embedded``: SQLite, no broker. ``broker``: a PostgreSQL database of its own on the machine's
server (created and dropped) and Redis, as in production, with one API process and with two
(``sarplan serve --workers 2``, unless ``--api-processes`` names one count).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path
from typing import Any

import httpx
import sqlalchemy as sa

from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.services.keys import create_key
from tests.faults.procs import REPO, ApiServer, clean_env

RESULTS = Path(__file__).resolve().parent / "results"
DEFAULTS: dict[str, Any] = {"shape": "per-robot", "api_processes": 1, "warm_up_s": 0}
"""The columns of rows stored before they were measured."""
PG_ADMIN = "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
REDIS = "redis://127.0.0.1:6379/14"


def strip_scenario() -> dict[str, Any]:
    """100 x 10 cells of 10 m, wheeled robots from 20 launch points on the south edge, 6 instants:
    a robot explores at most 5 cells besides its launch cell, so K = 550 needs more than 100
    (the planner's answer: 122, against a bound of 108, after about 110 s)."""
    return {
        "name": "load-strip",
        "area": {"width_m": 1000, "height_m": 100},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "launch_points": [{"x_m": 25 + 50 * i, "y_m": 5, "name": f"L{i}"} for i in range(20)],
        "exploration_rate": 0.55,
        "target_response_time_s": 60,
        "fleet": {"profile": "wheeled", "available": 200},
    }


def _keys(database_url: str, role: str, count: int) -> list[str]:
    """``count`` new keys of ``role`` in the default tenant (as ``sarplan keys create`` makes them)."""
    engine = make_engine(database_url)
    try:
        return [
            create_key(engine, tenant="default", role=role, label=f"{role} {i}").key for i in range(count)
        ]
    finally:
        engine.dispose()


def _report(robot: dict[str, Any], seq: int) -> dict[str, Any]:
    """Robot ``robot``'s report number ``seq + 1``, at ``seq`` s, where and as charged as its plan
    has it then (the plan's instants are 10 s apart)."""
    k = min(seq // 10, len(robot["path"]) - 1)
    point = robot["path"][k]
    return {
        "robot_id": robot["robot_id"],
        "seq": seq + 1,
        "t_s": float(seq),
        "x_m": point["x_m"],
        "y_m": point["y_m"],
        "battery": {"charge_j": robot["battery_j"][k]},
        "state": "exploring",
    }


def _client_loop(
    base: str, key: str, eid: str, fleet: list[dict[str, Any]], seconds: float, out: dict[str, list[float]]
) -> None:
    """One client posting the reports of ``fleet`` of each second as one batch: a robot (the
    per-robot shape) or a gateway for all of them (as ``sarplan bridge mqtt`` is)."""
    with httpx.Client(base_url=base, headers={"Authorization": f"Bearer {key}"}, timeout=30) as client:
        start = time.monotonic()
        for seq in range(int(seconds)):
            wait = start + seq - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            body = {"reports": [_report(robot, seq) for robot in fleet]}
            while True:
                began = time.perf_counter()
                response = client.post(f"/executions/{eid}/reports", json=body)
                out["latency_s"].append(time.perf_counter() - began)
                if response.status_code in (429, 503):
                    out["resent"].append(1.0)
                    time.sleep(float(response.headers.get("Retry-After", "1")))
                    continue
                if response.status_code != 200:
                    out["errors"].append(float(response.status_code))
                break


def _load(
    c: httpx.Client,
    base: str,
    keys: list[str],
    mission_id: str,
    fleet: list[dict[str, Any]],
    shape: str,
    seconds: float,
) -> tuple[str, dict[str, list[float]], float]:
    """A new execution of the mission, and ``seconds`` of reports into it: its id, what the
    clients saw and the time from the first send to the last answer."""
    eid = c.post(f"/missions/{mission_id}/executions", json={}).json()["id"]
    out: dict[str, list[float]] = {"latency_s": [], "errors": [], "resent": []}
    clients = [[r] for r in fleet] if shape == "per-robot" else [fleet]
    threads = [
        threading.Thread(target=_client_loop, args=(base, keys[i], eid, group, seconds, out))
        for i, group in enumerate(clients)
    ]
    began = time.monotonic()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return eid, out, time.monotonic() - began


def run(
    robots: int,
    seconds: float,
    mode: str,
    shape: str = "per-robot",
    api_processes: int = 1,
    warm_up_s: float = 0,
) -> dict[str, Any]:
    tmp = Path(tempfile.mkdtemp(prefix="sarplan-load-"))
    extra = {"SARPLAN_MAX_FLEET_SIZE": "200", "SARPLAN_API_WORKERS": str(api_processes)}
    database = None
    if mode == "broker":
        database = f"sarplan_load_{uuid.uuid4().hex[:8]}"
        with sa.create_engine(PG_ADMIN, isolation_level="AUTOCOMMIT").connect() as conn:
            conn.execute(sa.text(f'CREATE DATABASE "{database}"'))
        extra |= {
            "SARPLAN_DATABASE_URL": f"postgresql+psycopg://postgres@127.0.0.1:5432/{database}",
            "SARPLAN_BROKER_URL": REDIS,
            "SARPLAN_TASK_QUEUE": f"sarplan-load-{uuid.uuid4().hex[:6]}",
        }
    else:
        extra["SARPLAN_DATABASE_URL"] = f"sqlite:///{tmp / 'sarplan.db'}"
    env = clean_env(extra)
    worker = None
    api = ApiServer("api", env, tmp / "api.log")
    try:
        url = extra["SARPLAN_DATABASE_URL"]
        upgrade(url)
        admin = _keys(url, "admin", 1)[0]
        keys = _keys(url, "robot", robots)
        api.start()
        if mode == "broker":
            worker = subprocess.Popen(
                [sys.executable, "-m", "app.cli", "worker", "--concurrency", "1"],
                cwd=REPO, env=env, stdout=(tmp / "worker.log").open("wb"), stderr=subprocess.STDOUT,
            )  # fmt: skip
        with httpx.Client(
            base_url=api.base_url, headers={"Authorization": f"Bearer {admin}"}, timeout=60
        ) as c:
            mission_id = c.post("/missions", json=strip_scenario()).json()["id"]
            while c.get(f"/missions/{mission_id}").json()["status"] not in {
                "succeeded",
                "failed",
                "canceled",
            }:
                time.sleep(0.5)
            plan = c.get(f"/missions/{mission_id}/plan").json()
            if len(plan["robots"]) < robots:
                raise SystemExit(f"the plan has {len(plan['robots'])} robots, fewer than {robots}")
            fleet = plan["robots"][:robots]
            if warm_up_s:
                # The same load on an execution of its own first, then ended: the measured run
                # meets tables that already hold reports (and PostgreSQL's statistics of them).
                warm_id, _, _ = _load(c, api.base_url, keys, mission_id, fleet, shape, warm_up_s)
                c.post(f"/executions/{warm_id}/end")
            eid, out, elapsed = _load(c, api.base_url, keys, mission_id, fleet, shape, seconds)
            execution = c.get(f"/executions/{eid}").json()
            stored = execution["report_count"]
            listed, cursor = 0, None
            while True:
                page = c.get(
                    f"/executions/{eid}/reports",
                    params={"limit": 5000, **({"cursor": cursor} if cursor else {})},
                ).json()
                listed += len(page["items"])
                cursor = page["next_cursor"]
                if not cursor:
                    break
        sent = robots * int(seconds)
        lat = sorted(out["latency_s"])
        return {
            "mode": mode,
            "shape": shape,
            "api_processes": api_processes,
            "warm_up_s": warm_up_s,
            "robots": robots,
            "seconds": seconds,
            "sent": sent,
            "stored": stored,
            "listed": listed,
            "dropped": sent - stored,
            "errors": len(out["errors"]),
            "resent_429_503": len(out["resent"]),
            "rate_per_s": round(stored / elapsed, 1),
            "wanted_rate_per_s": robots,
            "p50_ms": round(1000 * statistics.median(lat), 1),
            "p95_ms": round(1000 * lat[int(0.95 * (len(lat) - 1))], 1),
            "p99_ms": round(1000 * lat[int(0.99 * (len(lat) - 1))], 1),
            "max_ms": round(1000 * lat[-1], 1),
            "elapsed_s": round(elapsed, 1),
        }
    finally:
        api.stop()
        if worker is not None:
            worker.terminate()
            worker.wait(timeout=30)
        if database is not None:
            with sa.create_engine(PG_ADMIN, isolation_level="AUTOCOMMIT").connect() as conn:
                conn.execute(sa.text(f'DROP DATABASE IF EXISTS "{database}" WITH (FORCE)'))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=60)
    parser.add_argument("--mode", choices=["embedded", "broker"], action="append")
    parser.add_argument("--shape", choices=["per-robot", "gateway"], action="append")
    parser.add_argument(
        "--api-processes",
        type=int,
        default=None,
        help="sarplan serve --workers in broker mode (default: 1 and 2)",
    )
    parser.add_argument(
        "--warm-up-s", type=float, default=0, help="the same load on an execution of its own first"
    )
    args = parser.parse_args()
    rows = [
        run(args.robots, args.seconds, mode, shape, processes, args.warm_up_s)
        for mode in args.mode or ["embedded", "broker"]
        for shape in args.shape or ["per-robot", "gateway"]
        for processes in (
            [1] if mode == "embedded" else [args.api_processes] if args.api_processes else [1, 2]
        )
    ]
    RESULTS.mkdir(exist_ok=True)
    stored = RESULTS / "execution_load.json"
    earlier = json.loads(stored.read_text()) if stored.exists() else []

    def key(r: dict[str, Any]) -> tuple[str, str, int, float]:
        return r["mode"], r.get("shape", "per-robot"), r.get("api_processes", 1), r.get("warm_up_s", 0)

    fresh = {key(r) for r in rows}
    rows = [r for r in earlier if key(r) not in fresh] + rows
    stored.write_text(json.dumps(rows, indent=2) + "\n")
    stamp = time.strftime("%Y-%m-%d %H:%M")
    columns = list(rows[-1])
    lines = [
        "# Report ingestion under load",
        "",
        "100 robots report once a second: each in its own request with its own robot key (per-robot), "
        "or all in one batch a second (gateway, as the MQTT bridge posts); `python -m bench.execution_load` "
        f"({stamp}, 2 cores, the API and the robots' threads on the same machine).",
        "",
        "| " + " | ".join(columns) + " |",
        "|" + "---|" * len(columns),
        *("| " + " | ".join(str(r.get(c, DEFAULTS.get(c))) for c in columns) + " |" for r in rows),
    ]
    (RESULTS / "execution_load.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
