"""Polling throughput and latency of the read endpoints, embedded mode (``python -m bench.api_polling``).

    python -m bench.api_polling [--pollers 50] [--requests 40] [--plan-requests 4] [--before COMMIT]

Starts ``sarplan serve`` on a fresh SQLite file and a free port, plans one 100 x 100-cell mission
(``100x100-10pct-wheeled`` of the benchmark suite: 9,007 free cells, 600 instants) and 19 small
ones to completion, so that a page of ``GET /missions`` holds 20 missions, then, with nothing
planning, runs each case below with ``--pollers`` concurrent clients sending ``--requests``
requests each (``--plan-requests`` for the plan, a document of about a megabyte; a fixed number
of requests, not a time):

- ``GET /missions/{id}`` of the big mission (the status poll the issue's 50 ms p99 target is for);
- ``GET /missions`` (the first page, 20 missions, the big one among them);
- ``GET /missions/{id}/plan`` with ``If-None-Match`` set to the plan's ETag (304 once ETags exist);
- ``GET /missions/{id}/plan`` unconditionally (the whole plan document, for comparison).

The pollers are asyncio tasks of one client process (httpx, one connection each); latency is
measured in the client from send to the last byte. ``--before COMMIT`` also runs the bench on the
service as it was at COMMIT (``git archive`` into a temporary folder, served from there with this
virtualenv) and reports both. Writes ``bench/results/api_polling.md``.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import platform
import statistics
import subprocess
import tarfile
import tempfile
import time
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any

import httpx

from bench.instances import grid_scenario
from tests.faults.procs import REPO, ApiServer, clean_env

RESULTS = Path(__file__).resolve().parent / "results"
SMALL_MISSIONS = 19


@dataclass(frozen=True)
class Case:
    name: str
    path: str
    requests: int
    conditional: bool = False


@dataclass(frozen=True)
class Result:
    case: str
    requests: int
    req_per_s: float
    p50_ms: float
    p95_ms: float
    p99_ms: float
    statuses: dict[int, int]
    kb_per_response: float


def _percentile(sorted_values: list[float], q: float) -> float:
    return sorted_values[min(len(sorted_values) - 1, round(q * (len(sorted_values) - 1)))]


def _wait(client: httpx.Client, mission_id: str, timeout_s: float) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        body: dict[str, Any] = client.get(f"/missions/{mission_id}").json()
        if body["status"] in ("succeeded", "failed", "canceled"):
            return body
        time.sleep(0.5)
    raise RuntimeError(f"mission {mission_id} did not finish within {timeout_s:g} s")


async def _run_case(base: str, case: Case, pollers: int, interval_s: float = 0.0) -> Result:
    headers: dict[str, str] = {}
    async with httpx.AsyncClient(base_url=base, timeout=60) as probe:
        first = await probe.get(case.path)
        first.raise_for_status()
        if case.conditional and "etag" in first.headers:
            headers["If-None-Match"] = first.headers["etag"]
    latencies: list[float] = []
    statuses: dict[int, int] = {}
    received = [0]

    async def poller(index: int) -> None:
        async with httpx.AsyncClient(base_url=base, timeout=60, headers=headers) as client:
            await client.get(case.path)  # warm the connection
            # Paced pollers (a dashboard waiting interval_s between polls) start spread evenly
            # over one interval, so that they do not all fire at once.
            next_send = time.perf_counter() + interval_s * index / pollers
            for _ in range(case.requests):
                if interval_s > 0:
                    await asyncio.sleep(max(0.0, next_send - time.perf_counter()))
                    next_send += interval_s
                started = time.perf_counter()
                response = await client.get(case.path)
                latencies.append(time.perf_counter() - started)
                statuses[response.status_code] = statuses.get(response.status_code, 0) + 1
                received[0] += len(response.content)

    started = time.perf_counter()
    await asyncio.gather(*(poller(i) for i in range(pollers)))
    elapsed = time.perf_counter() - started
    latencies.sort()
    return Result(
        case=case.name,
        requests=len(latencies),
        req_per_s=round(len(latencies) / elapsed, 1),
        p50_ms=round(1000 * statistics.median(latencies), 1),
        p95_ms=round(1000 * _percentile(latencies, 0.95), 1),
        p99_ms=round(1000 * _percentile(latencies, 0.99), 1),
        statuses=dict(sorted(statuses.items())),
        kb_per_response=round(received[0] / len(latencies) / 1024, 1),
    )


def measure(
    source: Path | None, pollers: int, requests: int, plan_requests: int, interval_s: float = 0.0
) -> tuple[list[Result], dict[str, Any]]:
    """Run every case against a fresh server (serving the code at ``source``, else this tree)."""
    workdir = Path(tempfile.mkdtemp(prefix="sarplan-polling-"))
    server = ApiServer("polling", serve_env(workdir, source), workdir / "serve.log")
    try:
        server.start()
        with server.client(timeout_s=60) as client:
            big = grid_scenario(
                "100x100-10pct-wheeled", 100, 100, 600, obstacle_fraction=0.1, available=40, seed=7
            )
            started = time.monotonic()
            big_id = client.post("/missions", json=big).json()["id"]
            done = _wait(client, big_id, 1800)
            planned_s = time.monotonic() - started
            for i in range(SMALL_MISSIONS):
                small_id = client.post(
                    "/missions", json=grid_scenario(f"small-{i}", 5, 5, 10, available=4)
                ).json()["id"]
                _wait(client, small_id, 120)
        plan = f"/missions/{big_id}/plan"
        cases = [
            Case("GET /missions/{id}", f"/missions/{big_id}", requests),
            Case("GET /missions (20 per page)", "/missions", requests),
            Case("GET /missions/{id}/plan, If-None-Match", plan, plan_requests, conditional=True),
            Case("GET /missions/{id}/plan", plan, plan_requests),
        ]
        results = [asyncio.run(_run_case(server.base_url, case, pollers, interval_s)) for case in cases]
    finally:
        server.stop(grace_s=30)
    mission = {
        "status": done["status"],
        "fleet_size": (done.get("result") or {}).get("fleet_size"),
        "planned_s": round(planned_s, 1),
    }
    return results, mission


def checkout(commit: str) -> Path:
    """The repository's tree at ``commit``, in a temporary folder."""
    archive = subprocess.run(["git", "archive", commit], cwd=REPO, capture_output=True, check=True).stdout
    folder = Path(tempfile.mkdtemp(prefix=f"sarplan-{commit[:8]}-"))
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    return folder


def serve_env(workdir: Path, source: Path | None, **extra: str) -> dict[str, str]:
    """The environment of a bench's ``sarplan serve``: a SQLite file in ``workdir``, the request
    rate and the tenant's active missions raised, warnings only, then ``extra``; serving the code
    at ``source`` (a ``checkout``) if given, else this tree."""
    env = {
        "SARPLAN_DATABASE_URL": f"sqlite:///{workdir / 'sarplan.db'}",
        "SARPLAN_RATE_LIMIT_PER_MINUTE": "100000000",
        "SARPLAN_TENANT_MAX_ACTIVE_MISSIONS": "1000",
        "SARPLAN_LOG_LEVEL": "WARNING",
        **extra,
    }
    if source is not None:
        # Import that tree's app, not this one (-P: the working directory is not on sys.path).
        env |= {"PYTHONPATH": str(source), "PYTHONSAFEPATH": "1"}
    return clean_env(env)


def _commit(ref: str) -> str:
    return subprocess.run(
        ["git", "log", "-1", "--format=%h %s", ref], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.strip()[:100]


def _table(results: list[Result]) -> list[str]:
    rows = [
        "| case | requests | req/s | p50 ms | p95 ms | p99 ms | statuses | KiB/response |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        statuses = ", ".join(f"{n} x {s}" for s, n in r.statuses.items())
        rows.append(
            f"| {r.case} | {r.requests} | {r.req_per_s} | {r.p50_ms} | {r.p95_ms} | {r.p99_ms} | "
            f"{statuses} | {r.kb_per_response} |"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pollers", type=int, default=50)
    parser.add_argument("--requests", type=int, default=40, help="requests per poller and case")
    parser.add_argument("--plan-requests", type=int, default=4, help="requests per poller to /plan")
    parser.add_argument("--before", help="also measure the service at this commit")
    parser.add_argument(
        "--interval-s",
        type=float,
        default=0.0,
        help="each poller waits this long between polls (0: back to back, the worst case); results "
        "go to api_polling_paced.md",
    )
    args = parser.parse_args()
    runs: list[tuple[str, list[Result], dict[str, Any]]] = []
    if args.before:
        results, mission = measure(
            checkout(args.before), args.pollers, args.requests, args.plan_requests, args.interval_s
        )
        runs.append((f"before: `{_commit(args.before)}`", results, mission))
    results, mission = measure(None, args.pollers, args.requests, args.plan_requests, args.interval_s)
    runs.append((f"now: `{_commit('HEAD')}` (and the working tree)", results, mission))

    lines = [
        "# Polling the read endpoints, embedded mode",
        "",
        f"`python -m bench.api_polling --pollers {args.pollers} --requests {args.requests} "
        f"--plan-requests {args.plan_requests}"
        + (f" --interval-s {args.interval_s:g}" if args.interval_s else "")
        + (f" --before {args.before}`" if args.before else "`"),
        "",
        f"{args.pollers} concurrent pollers (asyncio tasks of one client process, one connection "
        f"each) send {args.requests} requests each per case ({args.plan_requests} to the plan), once "
        f"a 100 x 100-cell mission (9,007 free cells, 600 instants) and {SMALL_MISSIONS} small ones "
        "have finished and nothing plans. Latency is measured in the client, send to last byte, so it "
        f"includes the client's own scheduling of {args.pollers} tasks on the same machine "
        f"({os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}, "
        "server and client sharing them, other engineers' test runs too).",
        "",
        (
            f"Paced: each poller sends one request every {args.interval_s:g} s (offered load "
            f"{args.pollers / args.interval_s:g} req/s), as a dashboard honouring Retry-After does."
            if args.interval_s
            else "Back to back: each poller sends its next request as soon as the last answer is in, so "
            "latency is the queue of all pollers behind one server process (the worst case)."
        ),
        "",
    ]
    for label, results, mission in runs:
        lines += [
            f"## {label}",
            "",
            f"Big mission: {mission['status']}, fleet size {mission['fleet_size']}, planned in "
            f"{mission['planned_s']} s (accepted to finished, polled).",
            "",
            *_table(results),
            "",
        ]
    RESULTS.mkdir(exist_ok=True)
    text = "\n".join(lines)
    (RESULTS / ("api_polling_paced.md" if args.interval_s else "api_polling.md")).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
