"""What a request's validation costs the API, and what it does to another client's poll
(``python -m bench.validation_cost``).

    python -m bench.validation_cost [--before COMMIT] [--concurrent 8]

Starts ``sarplan serve`` (embedded mode) on a fresh SQLite file and a free port, and sends each
worst case below once, measuring the server process's CPU (psutil ``cpu_times`` user + system,
before and after; the planning children are other processes) and the wall time to the answer:

- ``study-100``: the issue's study, about 50 KB: 100 points (``exploration_rate`` varied) of a
  polygon area of 1,201 positions over a 501 x 499 grid of 2 m cells, 7 box obstacles leaving
  10,100 free cells (above ``max_cells``, found only by rasterising): each point is at the grid
  and raster-work limits, and every one is refused;
- ``study-at-budget``: the most a study can be validated for since the count: points of
  ``mission-worst`` (varied ``exploration_rate``) up to the work budget, the last one invalid
  only once rasterised (a launch point in an obstacle), so every point is compiled and the
  study is refused;
- ``study-100-small``: 100 valid points of 30 x 30 cells, accepted (then canceled);
- ``mission-worst``: the worst mission the limits admit: the same polygon area with 19,997
  positions, the 7 obstacles (about 1.5 million point tests), 9,000 free cells, 1,000 blocked
  cells, 20 launch points, a base station and a mix of 8 inline profiles (3,999 compositions),
  accepted (then canceled);
- ``mixed-fleet``: 100 x 100 cells of 10 m, a base station, 8 profiles of 12 robots each
  (13^8 compositions, above ``max_compositions``);
- ``replan``: a replan of a finished 40 x 40-cell mission half-way, every robot active where
  its plan has it, with 80,000 explored cells listed (about 1 MB);
- ``profile-1mb``: ``PUT /profiles/{name}`` with 40,000 motion points (about 1 MB).

Then ``--concurrent`` copies of ``study-100`` and then of ``study-at-budget`` are sent at once
while another client polls a finished mission's status back to back (``GET /missions/{id}``):
its latency before (idle) and during, and each study's wall time. ``--before COMMIT`` also runs
everything on the service at COMMIT (``git archive``, served from there with this virtualenv).
``--slots`` lists the
``SARPLAN_VALIDATION_CONCURRENCY`` values to run the service as it is now with (``default``: its
own). Writes ``bench/results/validation_cost.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import psutil

from app.config import Settings
from bench.api_polling import _commit, _percentile, _wait, checkout, serve_env
from tests.faults.procs import ApiServer

RESULTS = Path(__file__).resolve().parent / "results"

LAT0, LON0 = 41.4, 2.15
SIDE_M = 1000.0
DLAT = SIDE_M / 111_320
DLON = SIDE_M / (111_320 * math.cos(math.radians(LAT0)))
# Box obstacles in the local frame (metres from the area's south-west corner): everything but
# about 200 m x 200 m in that corner, seven times over (each costs its window of point tests).
COVER = [{"x_m": 200.0, "y_m": -10.0, "width_m": 900.0, "height_m": 1100.0}] * 6 + [
    {"x_m": -10.0, "y_m": 202.0, "width_m": 300.0, "height_m": 900.0}
]


def _ring(per_side: int) -> list[list[float]]:
    """The 1 km square as a closed ring with ``per_side`` positions on each side."""
    points: list[list[float]] = []
    for i in range(per_side):
        points.append([LON0 + DLON * i / per_side, LAT0])
    for i in range(per_side):
        points.append([LON0 + DLON, LAT0 + DLAT * i / per_side])
    for i in range(per_side):
        points.append([LON0 + DLON * (1 - i / per_side), LAT0 + DLAT])
    for i in range(per_side):
        points.append([LON0, LAT0 + DLAT * (1 - i / per_side)])
    points.append(points[0])
    return points


def _profile(i: int) -> dict[str, Any]:
    return {
        "name": f"bench-{i}",
        "rx_w": 4.0 + i / 10,
        "tx_w": 4.95,
        "sensing_w": 12.0,
        "idle_w": 0.29,
        "motion_w_at_mps": [[1.0, 7.4]],
        "battery_j": 600_000.0,
        "max_speed_mps": 2.0,
    }


def _polygon_scenario(per_side: int, **changes: Any) -> dict[str, Any]:
    scenario: dict[str, Any] = {
        "name": "validation worst case",
        "area": {"polygon": {"type": "Polygon", "coordinates": [_ring(per_side)]}},
        "cell_size_m": 2.0,
        "speed_mps": 1.0,
        "exploration_rate": 0.5,
        "target_response_time_s": 1000,
        "obstacles": COVER,
        "fleet": {"profile": "wheeled", "available": 10},
    }
    scenario.update(changes)
    return scenario


def _rates(points: int) -> list[float]:
    return [round(0.1 + 0.8 * i / points, 4) for i in range(points)]


def worst_study() -> dict[str, Any]:
    """The issue's study: 100 points, each at the grid and raster limits, each refused."""
    return {
        "name": "worst study",
        "scenario": _polygon_scenario(300),
        "vary": {"exploration_rate": _rates(100)},
    }


def worst_mission() -> dict[str, Any]:
    """The worst mission the default limits admit (see the module docstring)."""
    launch = [{"x_m": 4.0 * i + 1, "y_m": 1.0 + 3 * i} for i in range(20)]
    available = [4, 4, 4, 1, 1, 1, 1, 1]
    return _polygon_scenario(
        4999,
        # 1,000 blocked cells in the free corner (rows 90-99), clear of the launch points.
        blocked_cells=[[c, r] for r in range(90, 100) for c in range(100)],
        launch_points=launch,
        base_station={"x_m": 3.3, "y_m": 7.7, "reference_distance_m": 1.3, "path_loss_exponent": 9.7},
        fleet={"mix": [{"profile": _profile(i), "available": n} for i, n in enumerate(available)]},
    )


def study_at_budget(points: int) -> dict[str, Any]:
    """``points`` points of the worst mission, the last one invalid once rasterised."""
    base = worst_mission()
    good = base["launch_points"]
    bad = [*good[:-1], {"x_m": 500.0, "y_m": 500.0}]  # in the obstacles
    return {
        "name": "study at the budget",
        "scenario": base,
        "vary": {
            "exploration_rate,launch_points": [[rate, good] for rate in _rates(points - 1)] + [[0.95, bad]]
        },
    }


def small_study() -> dict[str, Any]:
    scenario = {
        "name": "small",
        "area": {"width_m": 300.0, "height_m": 300.0},
        "cell_size_m": 10.0,
        "speed_mps": 1.0,
        "exploration_rate": 0.5,
        "target_response_time_s": 200,
        "fleet": {"profile": "wheeled", "available": 5},
    }
    return {"name": "100 small points", "scenario": scenario, "vary": {"exploration_rate": _rates(100)}}


def mixed_fleet() -> dict[str, Any]:
    return {
        "name": "mixed fleet",
        "area": {"width_m": 1000.0, "height_m": 1000.0},
        "cell_size_m": 10.0,
        "speed_mps": 1.0,
        "exploration_rate": 0.5,
        "target_response_time_s": 10_000,
        "base_station": {"x_m": 3.3, "y_m": 7.7, "reference_distance_m": 1.3, "path_loss_exponent": 10},
        "fleet": {"mix": [{"profile": _profile(i), "available": 12} for i in range(8)]},
    }


def replan_parent() -> dict[str, Any]:
    return {
        "name": "replan parent",
        "area": {"width_m": 400.0, "height_m": 400.0},
        "cell_size_m": 10.0,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "exploration_rate": 0.7,
        "target_response_time_s": 3000,
        "fleet": {"profile": "wheeled", "available": 20},
    }


def replan_report(plan: dict[str, Any]) -> dict[str, Any]:
    """Every robot active half-way where its plan has it, 80,000 explored cells listed."""
    half = len(plan["robots"][0]["path"]) // 2
    robots = [
        {
            "robot_id": r["robot_id"],
            "status": "active",
            "x_m": r["path"][half]["x_m"],
            "y_m": r["path"][half]["y_m"],
            "battery_j": r["battery_j"][half],
        }
        for r in plan["robots"]
    ]
    cells = [[p["col"], p["row"]] for r in plan["robots"] for p in r["path"]]
    explored = (cells * (80_000 // len(cells) + 1))[:80_000]
    return {
        "elapsed_s": plan["robots"][0]["path"][half]["time_s"],
        "robots": robots,
        "explored_cells": explored,
    }


def big_profile(name: str) -> dict[str, Any]:
    profile = _profile(0) | {"name": name, "max_speed_mps": 2.0}
    profile["motion_w_at_mps"] = [[round(2.0 * (i + 1) / 40_000, 7), 7.4] for i in range(40_000)]
    return profile


# --- measuring ----------------------------------------------------------------------------------


def _cpu_s(process: psutil.Process) -> float:
    times = process.cpu_times()
    return float(times.user + times.system)


def _send(client: httpx.Client, method: str, path: str, body: Any) -> httpx.Response:
    return client.request(
        method, path, content=json.dumps(body), headers={"Content-Type": "application/json"}
    )


def _summary(response: httpx.Response) -> str:
    if response.status_code < 400:
        return ""
    problem = response.json()
    errors = problem.get("errors") or []
    first = errors[0]["detail"] if errors else problem.get("detail", "")
    more = f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{errors[0]['pointer'] if errors else ''} {first[:160]}{more}".strip()


def measure_one(
    server: ApiServer, client: httpx.Client, name: str, method: str, path: str, body: Any
) -> dict[str, Any]:
    process = psutil.Process(server.pid)
    before = _cpu_s(process)
    started = time.perf_counter()
    response = _send(client, method, path, body)
    wall = time.perf_counter() - started
    cpu = _cpu_s(process) - before
    result = {
        "case": name,
        "bytes": len(json.dumps(body)),
        "status": response.status_code,
        "cpu_s": round(cpu, 3),
        "wall_s": round(wall, 3),
        "answer": _summary(response),
    }
    if response.status_code in (201, 202):
        location = response.headers.get("Location", "")
        if location.startswith("/studies/") or (
            location.startswith("/missions/") and "/replans" not in path and method == "POST"
        ):
            client.post(f"{location}/cancel")
    return result


def _poll_stats(latencies: list[float]) -> dict[str, float]:
    ms = [1000 * v for v in latencies]
    return {
        "polls": len(ms),
        "p50_ms": round(statistics.median(ms), 1),
        "p99_ms": round(_percentile(sorted(ms), 0.99), 1),
        "max_ms": round(max(ms), 1),
    }


def concurrent(server: ApiServer, mission_id: str, body: dict[str, Any], copies: int) -> dict[str, Any]:
    """``copies`` POST /studies of ``body`` at once while one client polls a status."""
    process = psutil.Process(server.pid)
    latencies: list[float] = []
    stop = threading.Event()

    def poll() -> None:
        with httpx.Client(base_url=server.base_url, timeout=120) as poller:
            while not stop.is_set():
                started = time.perf_counter()
                poller.get(f"/missions/{mission_id}").raise_for_status()
                latencies.append(time.perf_counter() - started)

    def post(_: int) -> tuple[int, float]:
        with httpx.Client(base_url=server.base_url, timeout=600) as client:
            started = time.perf_counter()
            response = _send(client, "POST", "/studies", body)
            return response.status_code, time.perf_counter() - started

    poller = threading.Thread(target=poll)
    poller.start()
    time.sleep(3)
    idle = _poll_stats(latencies)
    latencies.clear()
    before = _cpu_s(process)
    with ThreadPoolExecutor(copies) as pool:
        answers = list(pool.map(post, range(copies)))
    cpu = _cpu_s(process) - before
    stop.set()
    poller.join()
    statuses: dict[int, int] = {}
    for status, _ in answers:
        statuses[status] = statuses.get(status, 0) + 1
    walls = sorted(wall for _, wall in answers)
    return {
        "copies": copies,
        "statuses": dict(sorted(statuses.items())),
        "study_wall_s": [round(walls[0], 2), round(statistics.median(walls), 2), round(walls[-1], 2)],
        "server_cpu_s": round(cpu, 2),
        "poll_idle": idle,
        "poll_during": _poll_stats(latencies) if latencies else None,
    }


def measure(source: Path | None, copies: int, slots: int | None, budget_points: int) -> dict[str, Any]:
    workdir = Path(os.environ.get("TMPDIR", "/tmp")) / f"sarplan-validation-{os.getpid()}-{time.time_ns()}"
    workdir.mkdir(parents=True)
    extra = {"SARPLAN_TENANT_MAX_ACTIVE_STUDIES": "1000"}
    if slots is not None:
        extra["SARPLAN_VALIDATION_CONCURRENCY"] = str(slots)
    server = ApiServer("validation", serve_env(workdir, source, **extra), workdir / "serve.log")
    cases: list[dict[str, Any]] = []
    try:
        server.start()
        with server.client(timeout_s=600) as client:
            parent = client.post("/missions", json=replan_parent()).json()["id"]
            _wait(client, parent, 600)
            plan = client.get(f"/missions/{parent}/plan").json()
            runs = [
                ("study-100", "POST", "/studies", worst_study()),
                ("study-at-budget", "POST", "/studies", study_at_budget(budget_points)),
                ("study-100-small", "POST", "/studies", small_study()),
                ("mission-worst", "POST", "/missions", worst_mission()),
                ("mixed-fleet", "POST", "/missions", mixed_fleet()),
                ("replan", "POST", f"/missions/{parent}/replans", replan_report(plan)),
                ("profile-1mb", "PUT", "/profiles/bench-big", big_profile("bench-big")),
            ]
            for name, method, path, body in runs:
                cases.append(measure_one(server, client, name, method, path, body))
                print(json.dumps(cases[-1]), flush=True)
        together = {
            "study-100": concurrent(server, parent, worst_study(), copies),
            "study-at-budget": concurrent(server, parent, study_at_budget(budget_points), copies),
        }
        print(json.dumps(together), flush=True)
    finally:
        server.stop(grace_s=30)
    return {"cases": cases, "concurrent": together}


def _budget_points() -> int:
    """Points of ``study_at_budget`` that the default budget admits (counted by this tree)."""
    from app.planner import PlannerLimits, parse_scenario, scenario_work

    limits = PlannerLimits()
    per_point = scenario_work(parse_scenario(worst_mission(), limits), limits).total
    return max(2, limits.max_validation_work // per_point)


def _tables(label: str, run: dict[str, Any]) -> list[str]:
    lines = [
        f"## {label}",
        "",
        "| case | body KB | status | API CPU s | wall s | answer |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for c in run["cases"]:
        answer = c["answer"].replace("|", "\\|")
        kb = f"{c['bytes'] / 1024:.0f}"
        lines.append(f"| {c['case']} | {kb} | {c['status']} | {c['cpu_s']} | {c['wall_s']} | {answer} |")
    lines += [
        "",
        "| sent at once | statuses | each wall s (min, median, max) | API CPU s "
        "| poll idle p50 / p99 / max ms | poll during p50 / p99 / max ms (polls) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, t in run["concurrent"].items():
        statuses = ", ".join(f"{n} x {s}" for s, n in t["statuses"].items())
        idle, during = t["poll_idle"], t["poll_during"]
        during_text = (
            f"{during['p50_ms']} / {during['p99_ms']} / {during['max_ms']} ({during['polls']})"
            if during
            else "-"
        )
        lines.append(
            f"| {t['copies']} x {name} | {statuses} | {', '.join(map(str, t['study_wall_s']))} | "
            f"{t['server_cpu_s']} | {idle['p50_ms']} / {idle['p99_ms']} / {idle['max_ms']} | {during_text} |"
        )
    return [*lines, ""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", help="also measure the service at this commit")
    parser.add_argument("--concurrent", type=int, default=8, help="studies sent at once")
    parser.add_argument(
        "--slots",
        default="1,2,8",
        help="SARPLAN_VALIDATION_CONCURRENCY values to run the service as it is now with, comma-separated",
    )
    args = parser.parse_args()
    points = _budget_points()
    runs: list[tuple[str, dict[str, Any]]] = []
    if args.before:
        runs.append(
            (
                f"before: `{_commit(args.before)}`",
                measure(checkout(args.before), args.concurrent, None, points),
            )
        )
    default = Settings.model_fields["validation_concurrency"].get_default()
    for value in args.slots.split(","):
        slots = default if value == "default" else int(value)
        label = f"now: `{_commit('HEAD')}` (and the working tree), SARPLAN_VALIDATION_CONCURRENCY={slots}"
        runs.append(
            (
                label + (" (the default)" if slots == default else ""),
                measure(None, args.concurrent, slots, points),
            )
        )
    lines = [
        "# Validation cost: API CPU per request, and another client's poll",
        "",
        f"`python -m bench.validation_cost --concurrent {args.concurrent} --slots {args.slots}"
        + (f" --before {args.before}`" if args.before else "`"),
        "",
        f"{os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}; "
        "server, clients and other engineers' test runs share them. API CPU is the server process's "
        "user + system time across the request (the planning children are not in it); wall is "
        f"the client's. study-at-budget has {points} points (the default budget over one "
        "worst mission's count). The cases are described in `bench/validation_cost.py`.",
        "",
    ]
    for label, run in runs:
        lines += _tables(label, run)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "validation_cost.md").write_text("\n".join(lines))
    (RESULTS / "validation_cost.json").write_text(
        json.dumps([{"run": label, **run} for label, run in runs], indent=1)
    )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
