"""How long the service takes to recover from faults with its DEFAULT settings (no overrides).

    python -m bench.recovery [--kills 6] [--lost-rounds 3] [--killers 2]

Starts its own PostgreSQL cluster and Redis (never the machine's), an API and three workers with
the default settings (lease 30 s, heartbeat 10 s, reconciler every 10 s, re-send after 30 s, 3
attempts, one pool process per worker), then measures, from the fault:

- kill_child: kill -9 of the pool process solving a mission -> the mission running again;
- lost_message: Redis killed and restarted empty while missions wait in it -> each re-sent
  (its send time renewed by a reconciler), and -> running;
- killer: a mission whose pool process is killed on every attempt -> failed (worker-lost),
  from the first kill, with the gap between attempts.

Writes bench/results/recovery.md and recovery.json. Takes about 8-10 minutes.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from tests.faults.harness import FINISHED, Bounds, Harness, Sample, long_scenario, quick_scenario
from tests.faults.procs import ApiServer, PgCluster, RedisServer, Worker, as_utc, kill_everything, wait_until

RESULTS = Path(__file__).resolve().parent / "results"
WORKERS = ("w1", "w2", "w3")


def _log(message: str) -> None:
    print(f"[{datetime.now(UTC):%H:%M:%S}] {message}", file=sys.stderr, flush=True)


def kill_child(harness: Harness, api: ApiServer, bounds: Bounds, index: int) -> dict[str, Any]:
    """One mission, its solving pool process killed once; time until it runs again."""
    mission_id = harness.submit(api, long_scenario(f"kill-child-{index}", fleet=16))
    timeline = harness.watch(mission_id)
    harness.wait_running(mission_id, timeout_s=120, min_trials=5)
    pid = harness.signal_mission_process(mission_id, signal.SIGKILL)
    killed = time.monotonic()
    back = timeline.wait_first(
        mission_id,
        after=killed,
        where=lambda s: s.status == "running" and s.pid not in (None, pid),
        within_s=bounds.dead_worker_s + 60,
        what="the mission running again",
    )
    row = harness.mission(mission_id)
    # Stop it there: the measurement is done and the worker is needed for the next one.
    harness.client(api).post(f"/missions/{mission_id}/cancel")
    harness.wait_status(mission_id, FINISHED, timeout_s=120)
    return {
        "mission": mission_id,
        "killed_pid": pid,
        "rerun_by": row["worker"],
        "running_again_s": back - killed,
    }


def killer(harness: Harness, api: ApiServer, bounds: Bounds, index: int) -> dict[str, Any]:
    """One mission whose pool process is killed as soon as each attempt runs."""
    mission_id = harness.submit(api, long_scenario(f"killer-{index}", fleet=16))
    timeline = harness.watch(mission_id)
    kills: list[float] = []
    pid: int | None = None
    for _ in range(bounds.max_attempts):
        harness.wait_running(mission_id, timeout_s=bounds.dead_worker_s + 120, not_pid=pid)
        pid = harness.signal_mission_process(mission_id, signal.SIGKILL)
        kills.append(time.monotonic())
    failed = timeline.wait_first(
        mission_id,
        after=kills[0],
        where=lambda s: s.status in FINISHED,
        within_s=bounds.max_attempts * (bounds.dead_worker_s + 120),
        what="the killer mission to end",
    )
    row = harness.mission(mission_id)
    return {
        "mission": mission_id,
        "status": row["status"],
        "error_type": (row.get("error") or {}).get("type"),
        "attempts": [a["outcome"] for a in harness.ledger.attempts(mission_id)],
        "between_attempts_s": [b - a for a, b in itertools.pairwise(kills)],
        "failed_after_first_kill_s": failed - kills[0],
        "failed_after_last_kill_s": failed - kills[-1],
    }


def lost_messages(
    harness: Harness, api: ApiServer, server: RedisServer, workers: list[Worker], round_no: int
) -> list[dict[str, Any]]:
    """Every worker busy, three missions waiting in Redis; Redis killed and restarted empty."""
    busy = [harness.submit(api, long_scenario(f"busy-{round_no}-{i}", fleet=16)) for i in range(len(workers))]
    for mission_id in busy:
        harness.wait_running(mission_id, timeout_s=120)
    waiting = [harness.submit(api, quick_scenario(f"lost-{round_no}-{i}")) for i in range(3)]
    client = server.client()
    wait_until(lambda: client.llen(harness.queue) >= len(waiting), timeout_s=30, message="messages in Redis")
    client.close()
    timeline = harness.watch(*waiting)
    server.kill()
    time.sleep(1.0)
    server.restart()
    up = time.monotonic()
    up_wall = datetime.now(UTC)
    # Free the workers: the lost missions can then run as soon as they are sent again.
    for mission_id in busy:
        harness.client(api).post(f"/missions/{mission_id}/cancel")
    harness.wait_status(waiting, FINISHED, timeout_s=300)

    def resent(sample: Sample) -> bool:
        sent = as_utc(sample.enqueued_at)
        return sample.status != "queued" or (sent is not None and sent >= up_wall)

    out = []
    for mission_id in waiting:
        sent_at = timeline.first(mission_id, after=up, where=resent)
        running_at = timeline.first(mission_id, after=up, where=lambda s: s.status != "queued")
        out.append(
            {
                "mission": mission_id,
                "resent_s": None if sent_at is None else sent_at - up,
                "running_s": None if running_at is None else running_at - up,
                "status": harness.ledger.status(mission_id),
            }
        )
    harness.wait_status(busy, FINISHED, timeout_s=120)
    return out


def _summary(values: list[float]) -> dict[str, float | int | None]:
    if not values:
        return {"n": 0, "min": None, "median": None, "max": None}
    return {"n": len(values), "min": min(values), "median": statistics.median(values), "max": max(values)}


def _in_threads(*jobs: Callable[[], None]) -> None:
    """Run ``jobs`` side by side; re-raise the first error of any."""
    errors: list[BaseException] = []

    def guarded(job: Callable[[], None]) -> None:
        try:
            job()
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=guarded, args=(job,)) for job in jobs]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        raise errors[0]


def measure(
    args: argparse.Namespace, harness: Harness, server: RedisServer, bounds: Bounds
) -> dict[str, list[dict[str, Any]]]:
    """The kill_child and killer runs side by side, then the lost-message rounds."""
    workers, api = harness.start_with_api(*WORKERS, concurrency=None)
    _log(f"API and {len(workers)} workers up (default settings)")
    kill_results: list[dict[str, Any]] = []
    killer_results: list[dict[str, Any]] = []

    def run_kills() -> None:
        for i in range(args.kills):
            kill_results.append(kill_child(harness, api, bounds, i))
            _log(f"kill_child {i}: running again after {kill_results[-1]['running_again_s']:.1f} s")

    def run_killers() -> None:
        for i in range(args.killers):
            killer_results.append(killer(harness, api, bounds, i))
            _log(f"killer {i}: {killer_results[-1]}")

    _in_threads(run_kills, run_killers)
    lost: list[dict[str, Any]] = []
    for round_no in range(args.lost_rounds):
        lost += lost_messages(harness, api, server, workers, round_no)
        _log(f"lost_message round {round_no}: {lost[-3:]}")
    harness.check_ledger()
    return {"kill_child": kill_results, "killer": killer_results, "lost_message": lost}


def run_on_private_servers(args: argparse.Namespace, bounds: Bounds) -> dict[str, list[dict[str, Any]]]:
    """:func:`measure` on a PostgreSQL cluster and a Redis of its own, removed afterwards (the
    processes' logs are kept, and their tails shown, if it fails)."""
    work = Path(tempfile.mkdtemp(prefix="sarplan-bench-recovery-"))
    cluster = PgCluster()
    server = RedisServer(work / "redis")
    logs = ""
    try:
        cluster.start()
        server.start()
        harness = Harness(
            work / "world",
            database_url=cluster.new_database(),
            broker_url=server.url(),
            queue="bench-recovery",
            timing={},  # the service's defaults, nothing overridden
        )
        harness.dir.mkdir(parents=True, exist_ok=True)
        try:
            results = measure(args, harness, server, bounds)
        finally:
            logs = harness.logs(40)
            harness.close()
    except BaseException:
        sys.stderr.write(logs + f"\nlogs kept in {work}\n")
        raise
    else:
        shutil.rmtree(work, ignore_errors=True)
    finally:
        server.stop()
        cluster.destroy()
        kill_everything()
    return results


def _report(results: dict[str, list[dict[str, Any]]], bounds: Bounds, wall_time_s: float) -> dict[str, Any]:
    from app.config import Settings

    defaults = Settings()
    kill_results, killer_results, lost = results["kill_child"], results["killer"], results["lost_message"]
    return {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "code": _revision(),
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "settings": {
            key: getattr(defaults, key)
            for key in (
                "lease_s",
                "heartbeat_interval_s",
                "reconcile_interval_s",
                "requeue_after_s",
                "max_attempts",
                "worker_concurrency",
            )
        },
        "workers": len(WORKERS),
        "bounds_s": {
            "kill_child_running_again": bounds.dead_worker_s,
            "lost_message_resent": bounds.lost_message_s,
            "killer_failed": 300.0,
        },
        "kill_child": {
            "summary": _summary([r["running_again_s"] for r in kill_results]),
            "runs": kill_results,
        },
        "lost_message": {
            "resent": _summary([r["resent_s"] for r in lost if r["resent_s"] is not None]),
            "running": _summary([r["running_s"] for r in lost if r["running_s"] is not None]),
            "runs": lost,
        },
        "killer": {"runs": killer_results},
        "wall_time_s": wall_time_s,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--render", action="store_true", help="only rewrite recovery.md from recovery.json")
    parser.add_argument(
        "--kills", type=int, default=6, help="kill -9 of a solving pool process, one mission each"
    )
    parser.add_argument(
        "--lost-rounds", type=int, default=3, help="Redis restarts with three missions waiting"
    )
    parser.add_argument("--killers", type=int, default=2, help="missions killed on every attempt")
    args = parser.parse_args()
    if args.render:
        report = json.loads((RESULTS / "recovery.json").read_text())
        (RESULTS / "recovery.md").write_text(_markdown(report))
        return 0

    bounds = Bounds.of({}, slack_s=0.0)
    started = time.monotonic()
    results = run_on_private_servers(args, bounds)
    report = _report(results, bounds, time.monotonic() - started)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "recovery.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
    (RESULTS / "recovery.md").write_text(_markdown(report))
    print((RESULTS / "recovery.md").read_text())
    return 0


def _revision() -> str:
    """The commit measured: ``git rev-parse`` of this checkout, else $BENCH_CODE_REV (a copy)."""
    try:
        out = subprocess.run(
            ["git", "-C", str(RESULTS.parent.parent), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.TimeoutExpired):
        out = None
    if out is not None and out.returncode == 0:
        return out.stdout.strip()
    return os.environ.get("BENCH_CODE_REV", "unknown")


def _fmt(value: Any) -> str:
    return "-" if value is None else f"{value:.1f}"


def _markdown(report: dict[str, Any]) -> str:
    s = report["settings"]
    b = report["bounds_s"]
    kc = report["kill_child"]["summary"]
    rs = report["lost_message"]["resent"]
    rn = report["lost_message"]["running"]
    lines = [
        "# Recovery times with the default settings",
        "",
        f"`python -m bench.recovery` on {report.get('code', 'unknown')}, {report['date']}, "
        f"{report['machine']['cpus']} CPUs, "
        f"{report['workers']} workers of {s['worker_concurrency']} pool process(es), private PostgreSQL "
        f"and Redis. Settings: lease {s['lease_s']:g} s, heartbeat {s['heartbeat_interval_s']:g} s, "
        f"reconciler every {s['reconcile_interval_s']:g} s, re-send after {s['requeue_after_s']:g} s, "
        f"{s['max_attempts']} attempts. Times in seconds from the fault.",
        "",
        "| fault | measured until | n | min | median | max | design bound |",
        "|---|---|---|---|---|---|---|",
        f"| kill -9 of the solving pool process | running again | {kc['n']} | {_fmt(kc['min'])} | "
        f"{_fmt(kc['median'])} | {_fmt(kc['max'])} | {b['kill_child_running_again']:g} "
        "(lease + reconciler) |",
        f"| Redis killed, restarted empty | waiting mission sent again | {rs['n']} | {_fmt(rs['min'])} | "
        f"{_fmt(rs['median'])} | {_fmt(rs['max'])} | {b['lost_message_resent']:g} "
        "(re-send after + reconciler) |",
        f"| Redis killed, restarted empty | waiting mission running | {rn['n']} | {_fmt(rn['min'])} | "
        f"{_fmt(rn['median'])} | {_fmt(rn['max'])} | - |",
    ]
    for run in report["killer"]["runs"]:
        gaps = ", ".join(f"{g:.1f}" for g in run["between_attempts_s"])
        lines.append(
            f"| pool process killed on every attempt | {run['status']} ({run['error_type']}) | 1 | - | "
            f"{_fmt(run['failed_after_first_kill_s'])} | - | < {b['killer_failed']:g} "
            f"(design: {s['max_attempts']} x ~45 s); kills {gaps} s apart |"
        )
    lines += [
        "",
        "A killed pool process's mission waits for its lease to expire (30 s after the last renewal, "
        "which the heartbeat made about when the kill happened) and then for the next reconciler "
        "round (every 10 s in each worker and in the API, whose rounds run nearly in step when they "
        "started together); a mission killed on every attempt goes through that three times. The "
        "lost-message times count from Redis coming back; a reconciler sends a waiting mission "
        "again once its last send is older than the re-send delay, so the time depends on how long "
        "before the fault it was sent (here 2-3 s).",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
