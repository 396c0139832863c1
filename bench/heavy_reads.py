"""Heavy reads beside a running mission, embedded mode (``python -m bench.heavy_reads``).

    python -m bench.heavy_reads [--connections 50] [--duration-s 15] [--before COMMIT]

Starts ``sarplan serve`` on a fresh SQLite file and a free port, with two tenants' API keys
(``sarplan keys create``) and the request rate raised (``SARPLAN_RATE_LIMIT_PER_MINUTE``). Tenant
``alpha`` plans a 1 km x 1 km mission (100 x 100 cells of 10 m, 65 % to explore in 2,600 s:
27 wheeled robots, a plan of about 1.6 MB) and 20 small ones; tenant ``beta`` plans one small
mission. Then, while alpha's planner is kept busy by one more 1 km x 1 km mission after another
(a mission planning in the background all along), each case below is loaded by ``wrk`` (Debian's;
``--connections`` connections, 2 threads, ``--duration-s`` seconds, a 15 s timeout), with and
without ``Accept-Encoding: gzip`` where it matters:

- ``GET /missions/{id}/plan`` and ``GET /missions/{id}/plan.geojson`` of the 1 km mission;
- the same ``/plan`` with ``If-None-Match`` (a 304 once the ETag matches);
- ``GET /missions/{id}/figures/battery.png``;
- ``GET /missions?limit=100`` (alpha's 21 finished missions and the one planning);
- ``GET /missions/{id}`` of the 1 km mission (the status poll).

Meanwhile another client (tenant beta, one connection) polls its own mission's status every
50 ms; its latency is measured from send to last byte. Each document is fetched once before the
cases (a first request renders it). The load average of the machine is recorded before and after
each case: other engineers' runs share its cores. ``--before COMMIT`` also runs the bench on the
service as it was at COMMIT (``git archive`` into a temporary folder, served from there with this
virtualenv) and reports both. Writes ``bench/results/heavy_reads.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import httpx

from bench.api_polling import _commit, _percentile, _wait, checkout, serve_env
from bench.instances import grid_scenario
from tests.faults.procs import ApiServer

RESULTS = Path(__file__).resolve().parent / "results"
SMALL_MISSIONS = 20
ORIGIN = {"lon": 11.3426, "lat": 44.4949}
POLL_INTERVAL_S = 0.05


def big_mission(seed: int = 0) -> dict[str, Any]:
    """1 km x 1 km, 65 % in 260 instants: 27 wheeled robots (seed 0: an open area; others add
    a few random obstacles, for the background missions)."""
    scenario = grid_scenario(
        f"1km-{seed}",
        100,
        100,
        260,
        available=40,
        exploration_rate=0.65,
        obstacle_fraction=0.02 * (seed > 0),
        seed=seed,
    )
    scenario["area"]["origin"] = dict(ORIGIN)
    return scenario


@dataclass
class WrkResult:
    case: str
    req_per_s: float
    requests: int
    p50_ms: float
    p90_ms: float
    p99_ms: float
    max_ms: float
    non_2xx_3xx: int
    timeouts: int
    errors: int
    transfer_mb_per_s: float
    poll_p50_ms: float = 0.0
    poll_p99_ms: float = 0.0
    poll_max_ms: float = 0.0
    polls: int = 0
    server_cpu_ms_per_request: float = 0.0
    load_before: str = ""
    load_after: str = ""


@dataclass
class Run:
    label: str
    mission: dict[str, Any]
    results: list[WrkResult] = field(default_factory=list)
    background_finished: int = 0


def _ms(value: str) -> float:
    number, unit = re.fullmatch(r"([\d.]+)(us|ms|s|m)", value.strip()).groups()  # type: ignore[union-attr]
    return float(number) * {"us": 0.001, "ms": 1.0, "s": 1000.0, "m": 60000.0}[unit]


def _wrk(url: str, headers: dict[str, str], connections: int, duration_s: int) -> dict[str, Any]:
    argv = ["wrk", "-t2", f"-c{connections}", f"-d{duration_s}s", "--timeout", "15s", "--latency"]
    for name, value in headers.items():
        argv += ["-H", f"{name}: {value}"]
    out = subprocess.run([*argv, url], capture_output=True, text=True, check=True).stdout
    latency = dict(re.findall(r"^\s+(50|90|99)%\s+(\S+)\s*$", out, re.M))
    max_latency = re.search(r"Latency\s+\S+\s+\S+\s+(\S+)", out)
    done = re.search(r"(\d+) requests in", out)
    errors = re.search(r"Socket errors: connect (\d+), read (\d+), write (\d+), timeout (\d+)", out)
    non_2xx = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    rate = re.search(r"Requests/sec:\s+([\d.]+)", out)
    transfer = re.search(r"Transfer/sec:\s+([\d.]+)(\w+)", out)
    scale = {"B": 1 / 2**20, "KB": 1 / 1024, "MB": 1.0, "GB": 1024.0}
    return {
        "req_per_s": float(rate.group(1)) if rate else 0.0,
        "requests": int(done.group(1)) if done else 0,
        "p50_ms": _ms(latency["50"]) if "50" in latency else 0.0,
        "p90_ms": _ms(latency["90"]) if "90" in latency else 0.0,
        "p99_ms": _ms(latency["99"]) if "99" in latency else 0.0,
        "max_ms": _ms(max_latency.group(1)) if max_latency else 0.0,
        "non_2xx_3xx": int(non_2xx.group(1)) if non_2xx else 0,
        "timeouts": int(errors.group(4)) if errors else 0,
        "errors": sum(int(errors.group(i)) for i in (1, 2, 3)) if errors else 0,
        "transfer_mb_per_s": round(float(transfer.group(1)) * scale[transfer.group(2)], 1)
        if transfer
        else 0.0,
    }


class Poller(threading.Thread):
    """Another tenant's client polling its own mission's status every 50 ms."""

    def __init__(self, base: str, key: str, mission_id: str) -> None:
        super().__init__(daemon=True)
        self.client = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {key}"}, timeout=60)
        self.path = f"/missions/{mission_id}"
        self.latencies: list[float] = []
        self.failures = 0
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            started = time.perf_counter()
            try:
                ok = self.client.get(self.path).status_code == 200
            except httpx.HTTPError:
                ok = False
            self.latencies.append(time.perf_counter() - started)
            self.failures += not ok
            self.stop.wait(POLL_INTERVAL_S)
        self.client.close()


class Background(threading.Thread):
    """Keeps one 1 km x 1 km mission of tenant alpha planning, one after another."""

    def __init__(self, base: str, key: str) -> None:
        super().__init__(daemon=True)
        self.client = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {key}"}, timeout=60)
        self.stop = threading.Event()
        self.finished = 0
        self.running = threading.Event()

    def run(self) -> None:
        seed = 1
        while not self.stop.is_set():
            mission_id = self.client.post("/missions", json=big_mission(seed)).json()["id"]
            seed += 1
            while not self.stop.is_set():
                status = self.client.get(f"/missions/{mission_id}").json()["status"]
                if status == "running":
                    self.running.set()
                if status in ("succeeded", "failed", "canceled"):
                    self.finished += 1
                    break
                self.stop.wait(1.0)
            if self.stop.is_set():
                self.client.post(f"/missions/{mission_id}/cancel")
        self.client.close()


def _keys(env: dict[str, str]) -> tuple[str, str]:
    def create(tenant: str) -> str:
        out = subprocess.run(
            [sys.executable, "-m", "app.cli", "keys", "create", "--tenant", tenant, "--role", "operator"],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        return out.split()[0]

    return create("alpha"), create("beta")


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (not its children: the planner, the renderer)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _loadavg() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def measure(
    source: Path | None, label: str, connections: int, duration_s: int, planner_nice: int, only: list[str]
) -> Run:
    workdir = Path(tempfile.mkdtemp(prefix="sarplan-heavy-"))
    env = serve_env(workdir, source, SARPLAN_PLANNER_NICE=str(planner_nice))
    alpha, beta = _keys(env)
    server = ApiServer("heavy", env, workdir / "serve.log")
    run = Run(label, {})
    try:
        server.start()
        base = server.base_url
        a = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {alpha}"}, timeout=120)
        b = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {beta}"}, timeout=120)
        started = time.monotonic()
        big_id = a.post("/missions", json=big_mission()).json()["id"]
        done = _wait(a, big_id, 1800)
        planned_s = time.monotonic() - started
        for i in range(SMALL_MISSIONS):
            small = a.post("/missions", json=grid_scenario(f"small-{i}", 5, 5, 10, available=4)).json()["id"]
            _wait(a, small, 300)
        beta_id = b.post("/missions", json=grid_scenario("beta", 5, 5, 10, available=4)).json()["id"]
        _wait(b, beta_id, 300)
        mission = f"/missions/{big_id}"
        plan = a.get(f"{mission}/plan", headers={"Accept-Encoding": "identity"})
        first: dict[str, float] = {}
        for doc in ("plan", "plan.geojson", "figures/battery.png"):
            t0 = time.perf_counter()
            a.get(f"{mission}/{doc}", headers={"Accept-Encoding": "identity"}).raise_for_status()
            first[doc] = round(time.perf_counter() - t0, 2)
        gz = a.get(f"{mission}/plan", headers={"Accept-Encoding": "gzip"})
        run.mission = {
            "status": done["status"],
            "fleet_size": (done.get("result") or {}).get("fleet_size"),
            "planned_s": round(planned_s, 1),
            "plan_bytes": len(plan.content),
            "plan_gzip_bytes": int(gz.headers.get("content-length", len(gz.content)))
            if gz.headers.get("content-encoding") == "gzip"
            else None,
            "first_request_s": first,
        }
        etag = plan.headers.get("etag", "")
        auth = {"Authorization": f"Bearer {alpha}"}
        cases: list[tuple[str, str, dict[str, str]]] = [
            ("GET /plan", f"{mission}/plan", {"Accept-Encoding": "identity"}),
            ("GET /plan, gzip", f"{mission}/plan", {"Accept-Encoding": "gzip"}),
            ("GET /plan.geojson", f"{mission}/plan.geojson", {"Accept-Encoding": "identity"}),
            ("GET /plan.geojson, gzip", f"{mission}/plan.geojson", {"Accept-Encoding": "gzip"}),
            (
                "GET /plan, If-None-Match",
                f"{mission}/plan",
                {"Accept-Encoding": "identity", "If-None-Match": etag},
            ),
            ("GET /figures/battery.png", f"{mission}/figures/battery.png", {}),
            ("GET /missions?limit=100", "/missions?limit=100", {"Accept-Encoding": "identity"}),
            ("GET /missions/{id} (status)", mission, {}),
        ]
        cases = [case for case in cases if not only or any(word in case[0] for word in only)]
        background = Background(base, alpha)
        background.start()
        if not background.running.wait(300):
            raise RuntimeError("the background mission never started")
        for name, path, headers in cases:
            poller = Poller(base, beta, beta_id)
            load_before = _loadavg()
            poller.start()
            cpu_before = _cpu_s(server.pid)
            figures = _wrk(base + path, {**auth, **headers}, connections, duration_s)
            cpu_s = _cpu_s(server.pid) - cpu_before
            poller.stop.set()
            poller.join()
            polls = sorted(poller.latencies)
            run.results.append(
                WrkResult(
                    case=name,
                    **figures,
                    poll_p50_ms=round(1000 * statistics.median(polls), 1),
                    poll_p99_ms=round(1000 * _percentile(polls, 0.99), 1),
                    poll_max_ms=round(1000 * polls[-1], 1),
                    polls=len(polls),
                    server_cpu_ms_per_request=round(
                        1000 * cpu_s / max(1, figures["requests"] + len(polls)), 2
                    ),
                    load_before=load_before,
                    load_after=_loadavg(),
                )
            )
            print(run.results[-1], flush=True)
        background.stop.set()
        background.join(timeout=60)
        run.background_finished = background.finished
    finally:
        server.stop(grace_s=30)
        shutil.rmtree(workdir, ignore_errors=True)
    return run


def _table(run: Run) -> list[str]:
    rows = [
        "| case | req/s | p50 ms | p90 ms | p99 ms | max ms | non-2xx/3xx | timeouts | MB/s "
        "| server CPU ms/request | other tenant's poll p50 / p99 / max ms (polls) "
        "| load avg before -> after |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in run.results:
        rows.append(
            f"| {r.case} | {r.req_per_s:g} | {r.p50_ms:g} | {r.p90_ms:g} | {r.p99_ms:g} | {r.max_ms:g} | "
            f"{r.non_2xx_3xx} | {r.timeouts} | {r.transfer_mb_per_s:g} | {r.server_cpu_ms_per_request:g} | "
            f"{r.poll_p50_ms:g} / {r.poll_p99_ms:g} / {r.poll_max_ms:g} ({r.polls}) | "
            f"{r.load_before} -> {r.load_after} |"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connections", type=int, default=50)
    parser.add_argument("--duration-s", type=int, default=15)
    parser.add_argument("--before", help="also measure the service at this commit")
    parser.add_argument(
        "--planner-nice", type=int, default=0, help="SARPLAN_PLANNER_NICE of the served service (default 0)"
    )
    parser.add_argument("--cases", nargs="*", default=[], help="only the cases whose name holds one of these")
    args = parser.parse_args()
    options = (args.connections, args.duration_s, args.planner_nice, args.cases)
    if shutil.which("wrk") is None:
        raise SystemExit("wrk is missing: apt-get install -y wrk")
    runs: list[Run] = []
    if args.before:
        runs.append(measure(checkout(args.before), f"before: `{_commit(args.before)}`", *options))
    runs.append(measure(None, f"now: `{_commit('HEAD')}` (and the working tree)", *options))
    lines = [
        "# Heavy reads beside a running mission, embedded mode",
        "",
        f"`python -m bench.heavy_reads --connections {args.connections} --duration-s {args.duration_s}"
        + (f" --before {args.before}" if args.before else "")
        + (f" --planner-nice {args.planner_nice}" if args.planner_nice else "")
        + (" --cases " + " ".join(repr(c) for c in args.cases) if args.cases else "")
        + "`",
        "",
        f"wrk (2 threads, {args.connections} connections, {args.duration_s} s per case, 15 s timeout) "
        "against one `sarplan serve` (SQLite, embedded planner), while tenant alpha's planner plans "
        "one 1 km x 1 km mission after another, and tenant beta's client polls its own mission's "
        f"status every {POLL_INTERVAL_S * 1000:g} ms. The machine has {os.cpu_count()} cores "
        f"({platform.python_implementation()} {platform.python_version()}), shared by the server, "
        "its planning process, wrk, the poller and other engineers' test runs: the load average "
        "columns say how busy it was, and the server's own CPU time per request (user + system of the "
        "`sarplan serve` process, its planning and rendering children left out; wrk's requests and "
        "the poller's) is what a request costs whatever the machine's load. wrk's percentiles are "
        "over the requests that finished within the case; timeouts did not.",
        "",
    ]
    for run in runs:
        m = run.mission
        lines += [
            f"## {run.label}",
            "",
            f"1 km x 1 km mission: {m['status']}, {m['fleet_size']} robots, planned in {m['planned_s']} s; "
            f"plan {m['plan_bytes'] / 1e6:.2f} MB"
            + (f" ({m['plan_gzip_bytes'] / 1e3:.0f} kB gzip)" if m.get("plan_gzip_bytes") else "")
            + f"; first requests (s): {m['first_request_s']}. Background missions finished during "
            f"the cases: {run.background_finished} (one was planning all along).",
            "",
            *_table(run),
            "",
        ]
    RESULTS.mkdir(exist_ok=True)
    text = "\n".join(lines)
    (RESULTS / "heavy_reads.md").write_text(text)
    (RESULTS / "heavy_reads.json").write_text(json.dumps([asdict(r) for r in runs], indent=2))
    print(text)


if __name__ == "__main__":
    main()
