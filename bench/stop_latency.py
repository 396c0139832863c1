"""How fast a stop stops the CPU, through the service's own path (issue 19).

    python -m bench.stop_latency [--repeat 2] [--skip-http]

Each mission is stored in a fresh SQLite database and run by ``run_mission`` in a thread of this
process, as a Celery pool process or an embedded child runs it: claim, heartbeat, the planner in
a solver process (app.services.solver_supervisor), the outcome recorded. The solver process runs
under a phase probe (bench/stop_probe.py) that tells the planner's phase: greedy, state search,
model build, translation, and inside HiGHS its presolve or its solve. Once the planner is in the
phase asked for, the bench gives the stop signal:

- ``cancel``: the mission is canceled in the database (as ``POST /missions/{id}/cancel`` does);
  the heartbeat sees it at its next poll (1 s);
- ``lost``: another attempt takes the mission over (its attempt number moves on);
- ``deadline``: the mission's time budget is set so that it ends in the phase (from the phase's
  start in the cancel run of the same case).

The latency is from the signal to the solver process's CPU stopping: the process gone, or its
CPU time (user + system) growing by less than 20 ms over 0.5 s, counted from the last sample at
which it still grew. Then:

- the next mission in the same process after a cancel in presolve, against the same mission in
  a process where nothing was canceled; and the same through the planner in the planning
  process itself (the behaviour before the solver process, in a child process of the bench);
- from the user's side: a real ``sarplan serve`` (embedded, SQLite), ``POST .../cancel`` answered
  202, to its solver process's CPU stopping.

Writes bench/results/stop_latency.{md,json}.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import psutil

RESULTS = Path(__file__).resolve().parent / "results"
FLAT_S = 0.5
FLAT_CPU_S = 0.02
WAIT_S = 300.0
INTO_PRESOLVE_S = 1.0
"""The stop is given this long after HiGHS starts its presolve (which lasts about 10 s here)."""


# --- cases ------------------------------------------------------------------------------------


def _cases() -> dict[str, dict[str, Any]]:
    from bench.frontier_cases import family_t1, family_t2
    from bench.instances import SMALL_BATTERY, grid_scenario
    from bench.suite import suite

    suite_cases = {c.name: c.scenario for c in suite()}
    t1 = {c.name: c.scenario for c in family_t1()}
    t2 = {c.name: c.scenario for c in family_t2()}
    return {
        NEXT_CASE: suite_cases[NEXT_CASE],
        "100x100-10pct-wheeled": suite_cases["100x100-10pct-wheeled"],
        "t1-08-6x4-c8-err90-R6-n16-quadruped": t1["t1-08-6x4-c8-err90-R6-n16-quadruped"],
        "t2-13-10pct-corner-c4-err90-R9-wheeled": t2["t2-13-10pct-corner-c4-err90-R9-wheeled"],
        "16x16-10pct-small-battery-40": grid_scenario(
            "16x16-10pct-small-battery-40",
            16,
            16,
            40,
            profile=SMALL_BATTERY,
            obstacle_fraction=0.1,
            seed=3,
            available=8,
        ),
        # The paper formulation on 10x10 cells: about 9 s of build and translation, then a
        # HiGHS presolve of about 11 s, and a solve that runs to its time limit.
        PRESOLVE_CASE: presolve_scenario(),
    }


PRESOLVE_CASE = "paper-10x10-10pct-small-battery-40"
NEXT_CASE = "50x50-10pct-quadruped-err20"
"""About 4.4 s alone (bench/results/results.md): the greedy and the coverage stage, no MILP."""

PHASE_RUNS = [
    ("greedy", "100x100-10pct-wheeled"),
    ("state search", "t1-08-6x4-c8-err90-R6-n16-quadruped"),
    ("model build", "t2-13-10pct-corner-c4-err90-R9-wheeled"),
    ("translation", "t2-13-10pct-corner-c4-err90-R9-wheeled"),
    ("solve", "t2-13-10pct-corner-c4-err90-R9-wheeled"),
    ("model build", "16x16-10pct-small-battery-40"),
    ("translation", "16x16-10pct-small-battery-40"),
    ("solve", "16x16-10pct-small-battery-40"),
    ("model build", PRESOLVE_CASE),
    ("translation", PRESOLVE_CASE),
    ("presolve", PRESOLVE_CASE),
    ("solve", PRESOLVE_CASE),
]


def presolve_scenario() -> dict[str, Any]:
    from bench.instances import SMALL_BATTERY, grid_scenario

    return grid_scenario(
        PRESOLVE_CASE,
        10,
        10,
        40,
        profile=SMALL_BATTERY,
        obstacle_fraction=0.1,
        seed=3,
        available=4,
        formulation="paper",
    )


# --- the CPU of a process ---------------------------------------------------------------------


def _cpu_s(pid: int) -> float | None:
    """User + system seconds, None once the process is gone (or a zombie)."""
    try:
        proc = psutil.Process(pid)
        if proc.status() == psutil.STATUS_ZOMBIE:
            return None
        times = proc.cpu_times()
    except psutil.NoSuchProcess:
        return None
    return float(times.user + times.system)


def cpu_stopped(pid: int, since: float, timeout_s: float = WAIT_S) -> tuple[float, bool]:
    """Seconds from ``since`` until process ``pid``'s CPU stopped, and whether it is gone."""
    samples: list[tuple[float, float]] = []
    while time.monotonic() - since < timeout_s:
        now, cpu = time.monotonic(), _cpu_s(pid)
        if cpu is None:
            return max(0.0, now - since), True
        samples.append((now, cpu))
        window = [s for s in samples if s[0] >= now - FLAT_S]
        if now - samples[0][0] >= FLAT_S and cpu - window[0][1] < FLAT_CPU_S:
            # Stopped: since the last sample at which its CPU time still grew (10 ms ticks).
            last = next(s for s in samples if s[1] >= cpu - 0.005)
            return max(0.0, last[0] - since), False
        time.sleep(0.02)
    return float("inf"), False


# --- one mission through run_mission --------------------------------------------------------


class World:
    """A SQLite database, this process's solver pool under the phase probe, and the settings."""

    def __init__(self, workdir: Path) -> None:
        from app.db.engine import make_engine
        from app.db.migrate import upgrade
        from app.services import solver_supervisor

        self.phase_file = workdir / "phase"
        os.environ["SARPLAN_BENCH_PHASE_FILE"] = str(self.phase_file)
        solver_supervisor.SOLVER_MODULE = "bench.stop_probe"
        self.url = f"sqlite:///{workdir / 'bench.db'}"
        upgrade(self.url)
        self.engine = make_engine(self.url)

    def settings(self, **changes: Any) -> Any:
        from app.config import Settings

        return Settings(database_url=self.url, log_level="WARNING", max_cells=20_000, **changes)

    def phase(self) -> tuple[str, float]:
        try:
            name, at = self.phase_file.read_text().rsplit(" ", 1)
        except (OSError, ValueError):
            return "idle", 0.0
        return name, float(at)

    def accept(self, scenario: dict[str, Any], settings: Any) -> str:
        from app.db.models import DEFAULT_TENANT
        from app.services.missions import accept_mission
        from tests.fakes import Recorder

        accepted = accept_mission(
            self.engine, Recorder(), settings, DEFAULT_TENANT, scenario, idempotency_key=None
        )
        return str(accepted.record.mission.id)

    def start(self, mission_id: str, settings: Any) -> tuple[threading.Thread, dict[str, Any]]:
        from app.services.runner import run_mission

        done: dict[str, Any] = {}

        def run() -> None:
            done["outcome"] = run_mission(
                self.engine, mission_id, settings, worker=f"bench:{os.getpid()}"
            ).value
            done["at"] = time.monotonic()

        thread = threading.Thread(target=run, daemon=True)
        done["started"] = time.monotonic()
        thread.start()
        return thread, done

    def busy_solver(self) -> int | None:
        from app.services.solver_supervisor import _pools

        pool = _pools.get(os.getpid())
        if pool is None:
            return None
        pids = [solver.pid for solver in list(pool.busy.values())]
        return pids[0] if pids else None

    def wait_phase(self, phase: str, done: dict[str, Any]) -> float | None:
        """The instant the planner entered ``phase`` (None when the mission ended first)."""
        while "outcome" not in done and time.monotonic() - done["started"] < WAIT_S:
            name, at = self.phase()
            if name == phase and at >= done["started"]:
                return at
            time.sleep(0.01)
        return None

    def cancel(self, mission_id: str) -> None:
        from app.db.models import DEFAULT_TENANT
        from app.services.errors import ConflictError
        from app.services.missions import cancel_mission

        with contextlib.suppress(ConflictError):  # it ended first
            cancel_mission(self.engine, DEFAULT_TENANT, mission_id)

    def take_over(self, mission_id: str) -> None:
        import sqlalchemy as sa

        with self.engine.begin() as conn:
            conn.execute(
                sa.text("UPDATE missions SET attempt = attempt + 1 WHERE id = :m"), {"m": mission_id}
            )


def stop_run(
    world: World,
    case: str,
    scenario: dict[str, Any],
    phase: str,
    signal: str,
    offsets: dict[tuple[str, str], float],
) -> dict[str, Any]:
    row: dict[str, Any] = {"case": case, "phase": phase, "signal": signal}
    if signal == "deadline":
        if (case, phase) not in offsets:
            return {**row, "outcome": "no calibration"}
        budget = offsets[(case, phase)] + (INTO_PRESOLVE_S if phase == "presolve" else 0.5)
        settings = world.settings(mission_time_limit_s=budget, solver_time_limit_s=budget)
        scenario = {**scenario, "solver": {**scenario.get("solver", {}), "time_limit_s": budget}}
    else:
        settings = world.settings()
    mission_id = world.accept(scenario, settings)
    thread, done = world.start(mission_id, settings)
    if signal == "deadline":
        signal_at = done["started"] + budget
        while time.monotonic() < signal_at:
            time.sleep(0.005)
        row["phase_at_signal"] = world.phase()[0]
    else:
        entered = world.wait_phase(phase, done)
        if entered is None:
            thread.join(WAIT_S)
            return {**row, "outcome": f"{done.get('outcome')} before the phase"}
        offsets.setdefault((case, phase), entered - done["started"])
        if phase == "presolve":
            time.sleep(max(0.0, entered + INTO_PRESOLVE_S - time.monotonic()))
        row["phase_at_signal"] = world.phase()[0]
        (world.cancel if signal == "cancel" else world.take_over)(mission_id)
        signal_at = time.monotonic()
    pid = world.busy_solver()
    row["after_s"] = round(signal_at - done["started"], 2)
    if pid is None:
        thread.join(WAIT_S)
        return {**row, "outcome": done.get("outcome"), "latency_s": 0.0, "solver": "already idle"}
    latency, gone = cpu_stopped(pid, signal_at)
    thread.join(WAIT_S)
    row.update(
        latency_s=round(latency, 3),
        solver="killed" if gone else "idle",
        outcome=done.get("outcome"),
        outcome_after_s=round(done["at"] - signal_at, 3) if "at" in done else None,
    )
    return row


def next_mission(world: World, repeat: int) -> list[dict[str, Any]]:
    """The next mission after a cancel in presolve, and the same one with nothing canceled."""
    cases = _cases()
    rows = []
    for _ in range(repeat):
        settings = world.settings()
        for label in ("fresh", "after a cancel in presolve"):
            if label != "fresh":
                mission_id = world.accept(cases[PRESOLVE_CASE], settings)
                thread, done = world.start(mission_id, settings)
                entered = world.wait_phase("presolve", done)
                if entered is not None:
                    time.sleep(max(0.0, entered + INTO_PRESOLVE_S - time.monotonic()))
                world.cancel(mission_id)
                thread.join(WAIT_S)
            mission_id = world.accept(cases[NEXT_CASE], settings)
            thread, done = world.start(mission_id, settings)
            thread.join(WAIT_S)
            rows.append(
                {
                    "path": "solver process",
                    "run": label,
                    "case": NEXT_CASE,
                    "outcome": done.get("outcome"),
                    "duration_s": round(done["at"] - done["started"], 2),
                }
            )
    return rows


# --- before: the planner in the planning process itself --------------------------------------


def inprocess_child() -> list[dict[str, Any]]:
    """In a child process: the planner in a thread of this process, as before issue 19."""
    from app.config import Settings
    from app.planner import PlanningCanceled, builtin_profiles
    from app.services.solver_job import PlanJob, run_job
    from bench import stop_probe
    from bench.cancel_latency import _phase, _stack

    stop_probe._watch_highs_log()
    settings = Settings(max_cells=20_000)
    cases = _cases()
    profiles = builtin_profiles()

    def job(scenario: dict[str, Any]) -> PlanJob:
        profile = scenario["fleet"]["profile"]
        doc = profile if isinstance(profile, dict) else profiles[profile].model_dump(mode="json")
        return PlanJob(
            scenario=scenario,
            profiles=[doc],
            limits=settings.planner_limits,
            solver_time_limit_s=settings.solver_time_limit_s,
            solver_threads=settings.solver_threads,
            deadline=time.monotonic() + settings.mission_time_limit_s,
        )

    def timed(scenario: dict[str, Any]) -> float:
        started = time.monotonic()
        run_job(job(scenario), should_stop=lambda: False, on_progress=lambda _: None)
        return time.monotonic() - started

    timed(cases[NEXT_CASE])  # imports and first solve
    rows: list[dict[str, Any]] = [
        {
            "path": "in the planning process (before)",
            "run": "fresh",
            "case": NEXT_CASE,
            "duration_s": round(timed(cases[NEXT_CASE]), 2),
        }
    ]
    flag = threading.Event()
    done: dict[str, float] = {}

    def canceled_run() -> None:
        try:
            run_job(job(cases[PRESOLVE_CASE]), should_stop=flag.is_set, on_progress=lambda _: None)
        except PlanningCanceled:
            done["canceled"] = time.monotonic()

    thread = threading.Thread(target=canceled_run, daemon=True)
    thread.start()
    assert thread.ident is not None
    entered = None
    while thread.is_alive() and entered is None:
        if _phase(_stack(thread.ident)) == "solve" and stop_probe._highs_phase[0] == "presolve":
            entered = time.monotonic()
        time.sleep(0.01)
    time.sleep(INTO_PRESOLVE_S)
    flag.set()
    flagged = time.monotonic()
    thread.join(WAIT_S)
    after_cancel = timed(cases[NEXT_CASE])
    latency, _ = cpu_stopped(os.getpid(), time.monotonic())
    rows.append(
        {
            "path": "in the planning process (before)",
            "run": "after a cancel in presolve",
            "case": NEXT_CASE,
            "duration_s": round(after_cancel, 2),
            "canceled_after_s": round(done.get("canceled", float("nan")) - flagged, 3),
            "cpu_busy_after_next_s": round(latency, 2),
        }
    )
    return rows


def inprocess(repeat: int) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for _ in range(repeat):
        proc = subprocess.run(
            [sys.executable, "-m", "bench.stop_latency", "--inprocess-child"],
            capture_output=True,
            text=True,
            timeout=WAIT_S * 2,
        )
        lines = proc.stdout.strip().splitlines()
        rows += (
            json.loads(lines[-1])
            if lines
            else [{"path": "in the planning process (before)", "error": proc.stderr[-500:]}]
        )
    return rows


# --- the user's side: a real sarplan serve ------------------------------------------------


def _solver_of(server: Any) -> psutil.Process | None:
    for proc in server.descendants():
        try:
            if "app.services.solver_process" in " ".join(proc.cmdline()):
                return proc
        except psutil.NoSuchProcess:
            continue
    return None


def http_cancel(workdir: Path, repeat: int, presolve_cpu_s: float | None) -> list[dict[str, Any]]:
    """POST .../cancel (202) to the solver process's CPU stopping, through ``sarplan serve``."""
    from bench.instances import grid_scenario
    from tests.faults.procs import ApiServer

    env = {
        **os.environ,
        "SARPLAN_DATABASE_URL": f"sqlite:///{workdir / 'serve.db'}",
        "SARPLAN_LOG_LEVEL": "WARNING",
        "SARPLAN_EMBEDDED_WORKERS": "1",
        "SARPLAN_MAX_CELLS": "20000",
    }
    env.pop("SARPLAN_BROKER_URL", None)
    env.pop("SARPLAN_BENCH_PHASE_FILE", None)
    server = ApiServer("serve", env, workdir / "serve.log")
    rows = []
    try:
        server.start()
        with server.client(timeout_s=30) as client:
            warm = client.post("/missions", json=grid_scenario("warm", 5, 5, 10, available=4)).json()["id"]
            _wait_status(client, warm, {"succeeded"})
            for _ in range(repeat):
                solver = _solver_of(server)
                base = solver.cpu_times() if solver is not None else None
                mission_id = client.post("/missions", json=presolve_scenario()).json()["id"]
                _wait_status(client, mission_id, {"running"})
                row: dict[str, Any] = {"case": PRESOLVE_CASE}
                if solver is not None and base is not None and presolve_cpu_s is not None:
                    # Into the presolve by CPU seconds (less sensitive to a busy machine than
                    # wall time): those the bench's own run had used when it canceled there.
                    goal = base.user + base.system + presolve_cpu_s
                    while _cpu_s(solver.pid) is not None and (_cpu_s(solver.pid) or 0) < goal:
                        time.sleep(0.02)
                    row["at"] = "presolve (by CPU seconds)"
                else:
                    time.sleep(12)
                    row["at"] = "12 s after running"
                solver = _solver_of(server)
                response = client.post(f"/missions/{mission_id}/cancel")
                answered = time.monotonic()
                row["status_code"] = response.status_code
                if solver is None:
                    row["latency_s"] = None
                else:
                    latency, gone = cpu_stopped(solver.pid, answered)
                    row.update(latency_s=round(latency, 3), solver="killed" if gone else "idle")
                final = _wait_status(client, mission_id, {"canceled", "succeeded", "failed"})
                row["final_status"] = final["status"]
                rows.append(row)
    finally:
        server.stop(grace_s=60)
    return rows


def _wait_status(client: Any, mission_id: str, statuses: set[str]) -> dict[str, Any]:
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        body: dict[str, Any] = client.get(f"/missions/{mission_id}").json()
        if body["status"] in statuses:
            return body
        time.sleep(0.1)
    raise RuntimeError(f"mission {mission_id} never reached {statuses}")


# --- report -------------------------------------------------------------------------------------


def _table(rows: list[dict[str, Any]], columns: list[str]) -> list[str]:
    out = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        out.append("| " + " | ".join(str(row.get(c, "-")) for c in columns) + " |")
    return out


def _worst(rows: list[dict[str, Any]], key: Callable[[dict[str, Any]], str]) -> dict[str, float]:
    worst: dict[str, float] = {}
    for row in rows:
        if isinstance(row.get("latency_s"), float | int):
            worst[key(row)] = max(worst.get(key(row), 0.0), float(row["latency_s"]))
    return worst


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--skip-http", action="store_true")
    parser.add_argument(
        "--parts",
        default="stops,next,http",
        help="what to measure (stops, next, http); the stop rows of the last run are kept otherwise",
    )
    parser.add_argument("--inprocess-child", action="store_true")
    args = parser.parse_args()
    if args.inprocess_child:
        sys.stdout.write(json.dumps(inprocess_child()) + "\n")
        return
    started = time.strftime("%Y-%m-%d %H:%M:%S")
    workdir = Path(tempfile.mkdtemp(prefix="sarplan-stop-"))
    world = World(workdir)
    cases = _cases()
    offsets: dict[tuple[str, str], float] = {}
    parts = set(args.parts.split(","))
    stops: list[dict[str, Any]] = []
    stored = RESULTS / "stop_latency.json"
    stops_at = started
    if "stops" not in parts and stored.exists():
        previous = json.loads(stored.read_text())
        stops, stops_at = previous.get("stops", []), previous.get("stops_at", "an earlier run")
    for signal in ("cancel", "lost", "deadline") if "stops" in parts else ():
        runs = PHASE_RUNS if signal == "cancel" else [(p, c) for p, c in PHASE_RUNS if c == PRESOLVE_CASE]
        for phase, case in runs:
            for _ in range(args.repeat if signal == "cancel" else 1):
                try:
                    row = stop_run(world, case, cases[case], phase, signal, offsets)
                except Exception as exc:  # one failed run does not lose the others
                    row = {"case": case, "phase": phase, "signal": signal, "outcome": repr(exc)}
                stops.append(row)
                sys.stderr.write(json.dumps(row) + "\n")
    nexts = next_mission(world, args.repeat) + inprocess(args.repeat) if "next" in parts else []
    for row in nexts:
        sys.stderr.write(json.dumps(row) + "\n")
    https = []
    if "http" in parts and not args.skip_http:
        https = http_cancel(workdir, args.repeat, _presolve_cpu(world, cases))
    for row in https:
        sys.stderr.write(json.dumps(row) + "\n")
    report = {"stops": stops, "stops_at": stops_at, "next_mission": nexts, "http_cancel": https}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "stop_latency.json").write_text(json.dumps(report, indent=2) + "\n")
    worst = _worst(stops, lambda r: f"{r['signal']} in {r.get('phase_at_signal', r['phase'])}")
    lines = [
        "# Stop latency: from the stop signal to the solver's CPU stopping (issue 19)",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} CPUs (shared with other work), Python "
        f"{platform.python_version()}, run at {started}. "
        f"`python -m bench.stop_latency --repeat {args.repeat} --parts {args.parts}`"
        + (f" (the stop rows: the run at {stops_at})." if stops_at != started else "."),
        "",
        "Each mission runs through `run_mission` (claim, heartbeat, the planner in a solver process, the "
        "outcome recorded) on SQLite. Latency: from the signal (the cancel written to the database, "
        "another attempt taking the mission over, the mission's deadline) to the solver process gone or "
        f"the last growth of its CPU time (then less than {FLAT_CPU_S * 1000:g} ms over {FLAT_S:g} s). A "
        "cancel and a lost "
        "lease include the heartbeat's poll (up to 1 s); then the solver process has 0.75 s to answer "
        "before it is killed (1.5 s past a deadline).",
        "",
        *_table(
            stops,
            [
                "signal",
                "phase",
                "case",
                "after_s",
                "phase_at_signal",
                "latency_s",
                "solver",
                "outcome",
                "outcome_after_s",
            ],
        ),
        "",
        "Worst latency by signal and phase at the signal: "
        + ", ".join(f"{k} {v:.2f} s" for k, v in sorted(worst.items())),
        "",
        "## The next mission after a cancel",
        "",
        f"`{NEXT_CASE}` right after a cancel 1 s into the presolve of `{PRESOLVE_CASE}`, against the same "
        'mission with nothing canceled before. "in the planning process (before)": the planner in a thread '
        "of the process (as before issue 19; the stopped HiGHS run goes on in its thread); "
        "`cpu_busy_after_next_s` is how long that process kept using CPU after the next mission ended. "
        "The solver-process rows time `run_mission` (claim and storing the plan included), the others the "
        "planner alone, and the two ran minutes apart on a shared machine: compare the runs of one path.",
        "",
        *_table(
            nexts,
            ["path", "run", "case", "outcome", "duration_s", "canceled_after_s", "cpu_busy_after_next_s"],
        ),
        "",
    ]
    if https:
        lines += [
            "## From the user's side: `sarplan serve` (embedded, SQLite)",
            "",
            f"`POST /missions/{{id}}/cancel` of `{PRESOLVE_CASE}` in its presolve; latency from the 202 "
            "to the serve's solver process gone or idle.",
            "",
            *_table(https, ["case", "at", "status_code", "latency_s", "solver", "final_status"]),
            "",
        ]
    (RESULTS / "stop_latency.md").write_text("\n".join(lines))
    world.engine.dispose()


def _presolve_cpu(world: World, cases: dict[str, dict[str, Any]]) -> float | None:
    """CPU seconds a warm solver process uses from the job's start to 1 s into the presolve."""
    settings = world.settings()
    mission_id = world.accept(cases[PRESOLVE_CASE], settings)
    thread, done = world.start(mission_id, settings)
    time.sleep(0.2)
    pid = world.busy_solver()
    base = _cpu_s(pid) if pid is not None else None
    entered = world.wait_phase("presolve", done)
    used = None
    if entered is not None and pid is not None and base is not None:
        time.sleep(max(0.0, entered + INTO_PRESOLVE_S - time.monotonic()))
        now = _cpu_s(pid)
        used = None if now is None else round(now - base, 2)
    world.cancel(mission_id)
    thread.join(WAIT_S)
    return used


if __name__ == "__main__":
    main()
