"""One fault test's world: its database, its broker, the workers and APIs it starts, the short
timing settings they run with, the bounds derived from them, and the ledger checks every fault
test ends with (no mission lost, none planned twice, none stuck)."""

from __future__ import annotations

import itertools
import os
import random
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path
from typing import Any

import httpx

from tests.conftest import slow_scenario, small_scenario
from tests.faults.procs import (
    ApiServer,
    Ledger,
    ServiceProcess,
    Worker,
    as_utc,
    clean_env,
    wait_until,
    worker_pid,
)

FINISHED = frozenset({"succeeded", "failed", "canceled"})
ACTIVE = frozenset({"queued", "running", "canceling"})

# The short timing of the fault tests (SARPLAN_* names of the issue 7 design: lease, heartbeat,
# reconciler, re-send). The time limits keep the service's order (solver <= mission < soft <
# hard < visibility) and are far above any mission used here, except where a test lowers them.
SHORT_TIMING: dict[str, float] = {
    "LEASE_S": 6,
    "HEARTBEAT_INTERVAL_S": 2,
    "RECONCILE_INTERVAL_S": 2,
    "REQUEUE_AFTER_S": 6,
    "DB_RETRY_S": 120,
    "MAX_ATTEMPTS": 3,
    "SOLVER_TIME_LIMIT_S": 5,
    "MISSION_TIME_LIMIT_S": 120,
    "TASK_SOFT_TIME_LIMIT_S": 150,
    "TASK_TIME_LIMIT_S": 170,
    "BROKER_VISIBILITY_TIMEOUT_S": 200,
}

# Slack on every liveness bound: CI's machine has 2 cores and may be busy, so the bounds check
# that recovery happens at all within a few periods, not that it is fast.
SLACK_S = 20.0


def timing_env(timing: dict[str, float]) -> dict[str, str]:
    return {f"SARPLAN_{key}": f"{value:g}" for key, value in timing.items()}


@dataclass(frozen=True)
class Bounds:
    """Liveness bounds of the system under test, from its settings (design-issue7 "Bounds")."""

    lease_s: float
    reconcile_s: float
    requeue_after_s: float
    max_attempts: int
    slack_s: float = SLACK_S

    @classmethod
    def of(cls, timing: dict[str, float], slack_s: float = SLACK_S) -> Bounds:
        """From the SARPLAN_* values in ``timing``, the service's defaults for the others."""
        from app.config import Settings

        def value(key: str) -> float:
            if key in timing:
                return float(timing[key])
            return float(Settings.model_fields[key.lower()].default)

        return cls(
            lease_s=value("LEASE_S"),
            reconcile_s=value("RECONCILE_INTERVAL_S"),
            requeue_after_s=value("REQUEUE_AFTER_S"),
            max_attempts=int(value("MAX_ATTEMPTS")),
            slack_s=slack_s,
        )

    @property
    def dead_worker_s(self) -> float:
        """A dead worker's mission is running again within this."""
        return self.lease_s + self.reconcile_s + self.slack_s

    @property
    def lost_message_s(self) -> float:
        """A queued mission whose message was lost is sent again (and claimed) within this."""
        return self.requeue_after_s + self.reconcile_s + self.slack_s

    @property
    def orphan_cancel_s(self) -> float:
        """A cancel of a mission whose worker is gone ends it within this (its lease expires)."""
        return self.dead_worker_s

    @property
    def killer_s(self) -> float:
        """A mission that kills its worker on every attempt is failed within this."""
        return self.max_attempts * self.dead_worker_s


# --- scenarios ------------------------------------------------------------------------------------


def quick_scenario(name: str = "quick") -> dict[str, Any]:
    """Plans in well under a second."""
    return small_scenario(name=name)


def long_scenario(name: str = "long", fleet: int = 6) -> dict[str, Any]:
    """The serpentine maze of tests/conftest.py ``slow_scenario`` with ``fleet`` robots
    available: counting bounds rule out 1-4, then every fleet size up to ``fleet`` is a HiGHS
    trial, and with no fleet meeting the target the search then works out what all ``fleet``
    robots can explore. Measured alone on the pre-issue-7 planner: 11 s for 6 robots (trial 5
    after 1 s), 17 s for 7, a minute and more for 16; two or three at once on two cores take
    about twice as long. Only the time it takes matters here; no test reads its answer.
    """
    data = slow_scenario()
    data["name"] = name
    data["fleet"]["available"] = fleet
    return data


UNLIMITED_PLANNING: dict[str, float | str] = {
    "SOLVER_TIME_LIMIT_S": 900,
    "MISSION_TIME_LIMIT_S": 900,
    "TASK_SOFT_TIME_LIMIT_S": 950,
    "TASK_TIME_LIMIT_S": 1000,
    "BROKER_VISIBILITY_TIMEOUT_S": 1100,
}
"""Worker settings under which a trial and a mission may run as long as they like (15 minutes):
with :func:`presolve_scenario` the worker stays busy until the test cancels the mission."""


def presolve_scenario() -> dict[str, Any]:
    """The paper formulation on 12x12 cells and 100 instants: the counting bound rules out one
    robot, and the MILP of two (35,000 binaries, 2.0 million terms, just under the default
    max_model_terms) spends a minute and more in presolve, where HiGHS calls no callback
    (measured on a busy 2-core machine: 59 s of build, then still presolving when a 60 s time
    limit ended it)."""
    blocked = _random_blocked(12, 12, 0.1, seed=3)
    return {
        "name": "long-presolve",
        "area": {"width_m": 120, "height_m": 120},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "blocked_cells": blocked,
        "exploration_rate": 0.9,
        "target_response_time_s": 1000,
        "fleet": {"profile": "wheeled", "available": 2},
        "solver": {"formulation": "paper"},
    }


def _random_blocked(cols: int, rows: int, fraction: float, seed: int) -> list[list[int]]:
    rng = random.Random(seed)
    return [[c, r] for r in range(rows) for c in range(cols) if (c, r) != (0, 0) and rng.random() < fraction]


# --- a record of what the missions went through -----------------------------------------------


@dataclass(frozen=True)
class Sample:
    at: float  # time.monotonic()
    status: str
    worker: str | None
    attempt: int
    enqueued_at: Any

    @property
    def pid(self) -> int | None:
        return worker_pid(self.worker)


class Timeline:
    """Samples the missions' rows every ``interval_s`` in a thread, keeping each change of
    (status, worker, attempt, enqueued_at) with the time it was first seen. Rounds in which the
    database cannot be read are skipped (an outage test reads through it)."""

    def __init__(self, ledger: Ledger, mission_ids: Iterable[str], interval_s: float = 0.1) -> None:
        self._ledger = ledger
        self._ids = list(mission_ids)
        self._interval_s = interval_s
        self.samples: dict[str, list[Sample]] = {mission_id: [] for mission_id in self._ids}
        self.errors: list[BaseException] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="timeline", daemon=True)
        self._thread.start()

    def add(self, mission_id: str) -> None:
        self.samples.setdefault(mission_id, [])
        self._ids.append(mission_id)

    def _loop(self) -> None:
        while not self._stop.wait(self._interval_s):
            now = time.monotonic()
            for mission_id in list(self._ids):
                try:
                    row = self._ledger.mission(mission_id)
                except Exception as exc:
                    self.errors.append(exc)
                    continue
                sample = Sample(now, row["status"], row.get("worker"), row["attempt"], row.get("enqueued_at"))
                history = self.samples[mission_id]
                last = history[-1] if history else None
                if last is None or (last.status, last.worker, last.attempt, last.enqueued_at) != (
                    sample.status,
                    sample.worker,
                    sample.attempt,
                    sample.enqueued_at,
                ):
                    history.append(sample)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def first(self, mission_id: str, *, after: float, where: Callable[[Sample], bool]) -> float | None:
        """When the mission was first seen, at or after ``after``, in a state ``where`` holds."""
        history = self.samples[mission_id]
        for index, sample in enumerate(history):
            ends = history[index + 1].at if index + 1 < len(history) else float("inf")
            if ends >= after and where(sample):
                return max(sample.at, after)
        return None

    def wait_first(
        self, mission_id: str, *, after: float, where: Callable[[Sample], bool], within_s: float, what: str
    ) -> float:
        """Wait until the mission has been seen in a state ``where`` holds at or after ``after``,
        at most until ``after + within_s``; when (AssertionError past that)."""
        at = wait_until(
            lambda: self.first(mission_id, after=after, where=where),
            timeout_s=max(0.5, after + within_s - time.monotonic()),
            interval_s=0.1,
            message=lambda: f"{what} within {within_s:g} s: {self.text(mission_id, after)}",
        )
        assert at - after <= within_s, f"{what} after {at - after:.1f} s > {within_s:g} s"
        return at

    def text(self, mission_id: str, since: float = 0.0) -> str:
        changes = "; ".join(
            f"+{s.at - since:.1f}s {s.status} {s.worker} #{s.attempt}" for s in self.samples[mission_id]
        )
        errors = f" ({len(self.errors)} unreadable rounds, last: {self.errors[-1]!r})" if self.errors else ""
        return changes + errors


# --- the harness ----------------------------------------------------------------------------------


class Harness:
    """Starts and tracks the processes of one test; everything it started is stopped by
    :meth:`close` (the fixture's teardown), whatever happened."""

    def __init__(
        self,
        workdir: Path,
        *,
        database_url: str,
        broker_url: str | None,
        queue: str,
        timing: dict[str, float] | None = None,
    ) -> None:
        self.dir = workdir
        self.database_url = database_url
        self.broker_url = broker_url
        self.queue = queue
        self.timing = dict(SHORT_TIMING if timing is None else timing)
        self.bounds = Bounds.of(self.timing)
        self.ledger = Ledger(database_url)
        self.processes: list[ServiceProcess] = []
        self.submitted: list[str] = []
        self._clients: list[httpx.Client] = []
        self._timelines: list[Timeline] = []

    # --- processes

    def env(self, *, embedded: bool = False, **overrides: float | str) -> dict[str, str]:
        timing = {**self.timing, **{k: v for k, v in overrides.items() if not isinstance(v, str)}}
        env = {
            "SARPLAN_DATABASE_URL": self.database_url,
            "SARPLAN_TASK_QUEUE": self.queue,
            "SARPLAN_LOG_LEVEL": "INFO",
            # The harness polls its APIs often; the per-key rate limit is not under test here.
            "SARPLAN_RATE_LIMIT_PER_MINUTE": "1000000",
            **timing_env(timing),
            **{f"SARPLAN_{k}": v for k, v in overrides.items() if isinstance(v, str)},
        }
        if not embedded:
            assert self.broker_url is not None, "this harness has no broker"
            env["SARPLAN_BROKER_URL"] = self.broker_url
        return clean_env(env)

    def _worker(self, name: str, concurrency: int | None, overrides: dict[str, float | str]) -> Worker:
        return Worker(name, self.env(**overrides), self.dir / f"{name}.log", concurrency=concurrency)

    def start_worker(self, name: str, *, concurrency: int | None = 1, **overrides: float | str) -> Worker:
        (worker,) = self.start_workers(name, concurrency=concurrency, **overrides)
        return worker

    def start_workers(
        self, *names: str, concurrency: int | None = 1, **overrides: float | str
    ) -> list[Worker]:
        """Several workers started side by side (start-up is mostly imports)."""
        workers = [self._worker(name, concurrency, overrides) for name in names]
        self.start_together(workers)
        return workers

    def start_with_api(
        self, *names: str, concurrency: int | None = 1, **overrides: float | str
    ) -> tuple[list[Worker], ApiServer]:
        """Workers ``names`` and an API named "api" (broker mode), started side by side."""
        workers = [self._worker(name, concurrency, overrides) for name in names]
        api = ApiServer("api", self.env(**overrides), self.dir / "api.log")
        self.start_together([*workers, api])
        return workers, api

    def start_together(self, processes: Sequence[ServiceProcess]) -> None:
        for process in processes:
            self.processes.append(process)
            process.launch()
        for process in processes:
            process.wait_ready()

    def start_api(self, name: str, *, embedded: bool = False, **overrides: float | str) -> ApiServer:
        api = ApiServer(name, self.env(embedded=embedded, **overrides), self.dir / f"{name}.log")
        self.processes.append(api)
        api.start()
        return api

    def client(self, api: ApiServer) -> httpx.Client:
        client = api.client()
        self._clients.append(client)
        return client

    def watch(self, *mission_ids: str) -> Timeline:
        timeline = Timeline(self.ledger, mission_ids)
        self._timelines.append(timeline)
        return timeline

    def close(self) -> None:
        for timeline in self._timelines:
            timeline.stop()
        for client in self._clients:
            client.close()
        for process in reversed(self.processes):
            try:
                process.stop(grace_s=5)
            except Exception as exc:  # keep stopping the others
                sys.stderr.write(f"stopping {process.name} failed: {exc!r}\n")
                process.kill()
        self.ledger.close()

    def logs(self, lines: int = 80) -> str:
        return "\n".join(p.log_tail(lines) for p in self.processes)

    # --- missions

    def submit(self, api: ApiServer | httpx.Client, scenario: dict[str, Any]) -> str:
        client = api if isinstance(api, httpx.Client) else self.client(api)
        response = client.post("/missions", json=scenario)
        assert response.status_code == 202, response.text
        mission_id = str(response.json()["id"])
        self.submitted.append(mission_id)
        return mission_id

    def mission(self, mission_id: str) -> dict[str, Any]:
        return self.ledger.mission(mission_id)

    def wait_status(
        self, mission_ids: str | Iterable[str], statuses: Iterable[str], *, timeout_s: float, what: str = ""
    ) -> dict[str, dict[str, Any]]:
        """Wait until every mission is in one of ``statuses`` (read from the database)."""
        ids = [mission_ids] if isinstance(mission_ids, str) else list(mission_ids)
        wanted = set(statuses)

        def done() -> dict[str, dict[str, Any]] | None:
            rows = self.ledger.missions(ids)
            return rows if all(row["status"] in wanted for row in rows.values()) else None

        return wait_until(
            done,
            timeout_s=timeout_s,
            interval_s=0.25,
            message=lambda: f"{what or 'missions'} to be {sorted(wanted)}: {self._describe(ids)}",
        )

    def wait_running(
        self,
        mission_id: str,
        *,
        timeout_s: float,
        not_pid: int | None = None,
        min_trials: int = 0,
        what: str = "",
    ) -> dict[str, Any]:
        """Wait until the mission is ``running`` under a worker whose pid is known (and is not
        ``not_pid``), with at least ``min_trials`` trials recorded; the mission row."""

        def running() -> dict[str, Any] | None:
            row = self.ledger.mission(mission_id)
            pid = worker_pid(row.get("worker"))
            if row["status"] != "running" or pid is None or pid == not_pid:
                return None
            if min_trials and self.ledger.trial_count(mission_id) < min_trials:
                return None
            return row

        return wait_until(
            running,
            timeout_s=timeout_s,
            interval_s=0.1,
            message=lambda: (
                f"{what or mission_id} to be running"
                + (f" on another process than {not_pid}" if not_pid else "")
                + f": {self._describe([mission_id])}"
            ),
        )

    def owns(self, pid: int) -> bool:
        """Whether ``pid`` is one of the processes this test started (or a child of one)."""
        return any(pid in process.group_pids() for process in self.processes if process.process is not None)

    def mission_pid(self, mission_id: str) -> int:
        """The pid of the process running the mission (its ``worker`` column), checked to be ours."""
        row = self.ledger.mission(mission_id)
        pid = worker_pid(row.get("worker"))
        assert pid is not None, f"mission {mission_id} names no process: {row.get('worker')!r}"
        assert self.owns(pid), f"pid {pid} of mission {mission_id} is not a process of this test"
        return pid

    def signal_mission_process(self, mission_id: str, sig: int) -> int:
        """Send ``sig`` to the process running the mission; its pid."""
        status = self.ledger.status(mission_id)
        assert status == "running", (
            f"mission {mission_id} is {status}, no longer running: it finished before the fault "
            "could be injected (a longer scenario is needed)"
        )
        pid = self.mission_pid(mission_id)
        os.kill(pid, sig)
        return pid

    def send_deliveries(self, mission_id: str, times: int) -> None:
        """Send ``sarplan.plan_mission(mission_id)`` by name ``times`` times, as the API does."""
        from celery import Celery

        from app.config import Settings
        from app.services.queue import PLAN_MISSION_TASK, celery_config

        settings = Settings(database_url=self.database_url, broker_url=self.broker_url, task_queue=self.queue)
        app = Celery("faults-client", set_as_current=False)
        app.conf.update(celery_config(settings))
        try:
            for _ in range(times):
                app.send_task(PLAN_MISSION_TASK, args=[mission_id])
        finally:
            app.close()

    def _describe(self, ids: Iterable[str]) -> str:
        try:
            out = []
            for mission_id in ids:
                row = self.ledger.mission(mission_id)
                out.append(
                    f"\n  {mission_id}: status={row['status']} attempt={row.get('attempt')} "
                    f"worker={row.get('worker')} heartbeat_at={row.get('heartbeat_at')} "
                    f"lease_expires_at={row.get('lease_expires_at')} error={row.get('error')} "
                    f"attempts={self._attempts_text(mission_id)}"
                )
            return "".join(out)
        except Exception as exc:
            return f"(database unreadable: {exc!r})"

    def _attempts_text(self, mission_id: str) -> str:
        try:
            return str(
                [
                    (a["attempt"], a["worker"], a["outcome"], str(a["claimed_at"]), str(a["finished_at"]))
                    for a in self.ledger.attempts(mission_id)
                ]
            )
        except Exception as exc:
            return f"(no attempts table: {type(exc).__name__})"

    # --- the checks every fault test ends with

    def check_ledger(self, mission_ids: Iterable[str] | None = None, *, finished: bool = True) -> None:
        """No mission lost (each finished, when ``finished``), none planned twice (attempts of
        one mission never overlap in time, at most one succeeded attempt, at most one plan; a
        succeeded mission has exactly one plan, from its last attempt)."""
        ids = list(self.submitted if mission_ids is None else mission_ids)
        problems: list[str] = []
        for mission_id in ids:
            problems += mission_problems(self.ledger, mission_id, finished=finished)
        assert not problems, "\n".join(problems)


def attempt_interval(attempt: dict[str, Any]) -> tuple[Any, Any]:
    """[claimed_at, end] of an attempt; its end is when it finished, else its last heartbeat
    (the last sign of life of a worker that died), else its claim."""
    start = as_utc(attempt["claimed_at"])
    end = as_utc(attempt["finished_at"]) or as_utc(attempt.get("heartbeat_at")) or start
    return start, end


def mission_problems(ledger: Ledger, mission_id: str, *, finished: bool) -> list[str]:
    mission = ledger.mission(mission_id)
    attempts = ledger.attempts(mission_id)
    plans = ledger.plan_count(mission_id)
    status = mission["status"]
    where = f"mission {mission_id} ({mission['name']}, {status}, attempts {[(a['attempt'], a['worker'], a['outcome']) for a in attempts]})"  # noqa: E501
    problems = []
    if finished and status not in FINISHED:
        problems.append(f"{where}: not finished")
    if status not in FINISHED | ACTIVE:
        problems.append(f"{where}: unknown status")
    # A released attempt (its worker shut down) does not count, so its number is used again.
    counted = [a["attempt"] for a in attempts if a["outcome"] != "released"]
    if len(set(counted)) != len(counted):
        problems.append(f"{where}: attempt numbers repeat")
    open_attempts = [a for a in attempts if a["outcome"] is None]
    if len(open_attempts) > 1 or (open_attempts and open_attempts[-1] is not attempts[-1]):
        problems.append(f"{where}: attempts left open: {[a['attempt'] for a in open_attempts]}")
    if status in FINISHED and open_attempts:
        problems.append(f"{where}: finished with attempt {open_attempts[-1]['attempt']} still open")
    for before, after in itertools.pairwise(attempts):
        _, end = attempt_interval(before)
        start, _ = attempt_interval(after)
        if end is not None and start is not None and end > start + timedelta(milliseconds=1):
            problems.append(
                f"{where}: attempt {before['attempt']} (ended {end}) overlaps attempt "
                f"{after['attempt']} (claimed {start})"
            )
    succeeded = [a for a in attempts if a["outcome"] == "succeeded"]
    if len(succeeded) > 1:
        problems.append(f"{where}: {len(succeeded)} attempts succeeded")
    if plans > 1:
        problems.append(f"{where}: {plans} plans")
    if status == "succeeded":
        if plans != 1:
            problems.append(f"{where}: succeeded with {plans} plans")
        if len(succeeded) != 1:
            problems.append(f"{where}: succeeded with {len(succeeded)} succeeded attempts")
        elif attempts and attempts[-1] is not succeeded[0]:
            problems.append(f"{where}: the succeeded attempt is not the last one")
    elif plans:
        problems.append(f"{where}: has a plan but is {status}")
    if status == "failed" and not (mission.get("error") or {}).get("type"):
        problems.append(f"{where}: failed without a reason")
    return problems
