"""A stop stops the computation, not only the status (issue 19, section 4).

- A cancel while HiGHS presolves (which calls no callback, so it cannot be interrupted) stops
  the CPU of the worker's planning process and of everything it started; the same worker then
  plans the next mission.
- kill -9 of an embedded ``sarplan serve`` takes its planning child and that child's solver
  process with it; a service restarted on the same SQLite file takes the mission over once its
  lease expires, and it succeeds exactly once more.

Neither verdict depends on the machine's speed: the presolve lasts minutes (far longer than the
window the stop is given), and the orphaned mission would need minutes to finish by itself.
"""

from __future__ import annotations

import os
import signal
import time

import psutil
import pytest

from tests.faults.harness import (
    FINISHED,
    SLACK_S,
    UNLIMITED_PLANNING,
    Harness,
    long_scenario,
    presolve_scenario,
    quick_scenario,
)
from tests.faults.procs import wait_until, worker_node, worker_pid

pytestmark = pytest.mark.faults

STOP_S = 10.0
"""Once the mission is ``canceled``, the CPU has this long to stop (the solver process is then
already gone: bench/results/stop_latency.md). The presolve would go on for a minute and more."""
FLAT_S = 2.0
FLAT_CPU_S = 0.2
"""Stopped: the processes used less than this CPU over FLAT_S (HiGHS uses FLAT_S of it)."""


# --- CPU of a process tree ------------------------------------------------------------------------


def _tree(pid: int) -> list[psutil.Process]:
    try:
        root = psutil.Process(pid)
        return [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _thread_cpu(processes: list[psutil.Process]) -> dict[tuple[int, int], float]:
    """CPU seconds of each thread but the main one of each process (HiGHS runs in its own)."""
    out: dict[tuple[int, int], float] = {}
    for proc in processes:
        try:
            for thread in proc.threads():
                if thread.id != proc.pid:
                    out[(proc.pid, thread.id)] = thread.user_time + thread.system_time
        except psutil.NoSuchProcess:
            continue
    return out


def _cpu_s(processes: list[psutil.Process]) -> float:
    total = 0.0
    for proc in processes:
        try:
            if proc.status() == psutil.STATUS_ZOMBIE:
                continue
            times = proc.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += times.user + times.system
    return total


def _highs_running(pid: int) -> bool:
    """A thread other than a main thread, in the process or below it, is using a CPU."""
    processes = _tree(pid)
    before = _thread_cpu(processes)
    time.sleep(1.0)
    after = _thread_cpu(processes)
    return any(after[key] - before.get(key, after[key]) > 0.5 for key in after)


def _cpu_flat(processes: list[psutil.Process]) -> bool:
    """Those of ``processes`` still there used less than FLAT_CPU_S over FLAT_S."""
    before = _cpu_s(processes)
    time.sleep(FLAT_S)
    return _cpu_s(processes) - before < FLAT_CPU_S


def test_a_cancel_during_presolve_stops_the_cpu(harness: Harness) -> None:
    # The trial and the mission may run as long as they like: only the cancel stops them.
    (worker,), api = harness.start_with_api("w1", concurrency=1, **UNLIMITED_PLANNING)
    client = harness.client(api)

    mission_id = harness.submit(api, presolve_scenario())
    harness.wait_running(mission_id, timeout_s=60)
    pid = harness.mission_pid(mission_id)
    wait_until(
        lambda: _highs_running(pid),
        timeout_s=300,
        interval_s=0,
        message=lambda: f"HiGHS to run for mission {mission_id}: {harness.mission(mission_id)}",
    )
    time.sleep(2.0)  # well inside the presolve
    # The processes that work on the mission now (a solver process started after the cancel
    # to replace a killed one is not working on it).
    working = _tree(pid)
    response = client.post(f"/missions/{mission_id}/cancel")
    assert response.status_code == 202, response.text
    harness.wait_status(mission_id, FINISHED, timeout_s=1.0 + SLACK_S, what="the canceled mission")
    assert harness.mission(mission_id)["status"] == "canceled"
    wait_until(
        lambda: _cpu_flat(working),
        timeout_s=STOP_S,
        interval_s=0,
        message=lambda: f"the CPU of process {pid} and its children to stop: {working}",
    )

    # The planning process is the same one, and it plans the next mission.
    assert psutil.pid_exists(pid) and pid in worker.pool_children(), "a cancel does not kill the child"
    after = harness.submit(api, quick_scenario("after-cancel"))
    done = harness.wait_status(after, FINISHED, timeout_s=60, what="the next mission on the same worker")
    assert done[after]["status"] == "succeeded", done
    assert worker_node(done[after]["worker"]) == worker.nodename
    assert worker_pid(done[after]["worker"]) == pid
    harness.check_ledger()


def _alive(processes: list[psutil.Process]) -> list[int]:
    alive = []
    for proc in processes:
        try:
            if proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE:
                alive.append(proc.pid)
        except psutil.NoSuchProcess:
            continue
    return alive


def test_kill_9_of_an_embedded_service_takes_its_planning_processes_with_it(
    embedded_harness: Harness,
) -> None:
    harness = embedded_harness
    bounds = harness.bounds
    a = harness.start_api("a", embedded=True, EMBEDDED_WORKERS=1)
    # 16 robots: planned alone this takes a minute and more (tests/faults/harness.py).
    mission_id = harness.submit(a, long_scenario("orphaned", fleet=16))
    harness.wait_running(mission_id, timeout_s=60, min_trials=5)
    child = harness.mission_pid(mission_id)
    planning = _tree(child)
    solvers = [p for p in planning if "app.services.solver_process" in " ".join(p.cmdline())]
    assert solvers, f"no solver process under the planning process {child}: {planning}"

    os.kill(a.pid, signal.SIGKILL)
    wait_until(
        lambda: not _alive(planning),
        timeout_s=30,
        message=lambda: f"the planning child and its solver process to exit: {_alive(planning)}",
    )
    assert harness.mission(mission_id)["status"] == "running", "nobody finished the mission meanwhile"

    b = harness.start_api("b", embedded=True, EMBEDDED_WORKERS=1)
    done = harness.wait_status(mission_id, FINISHED, timeout_s=bounds.dead_worker_s + 240)
    assert done[mission_id]["status"] == "succeeded", done
    assert [x["outcome"] for x in harness.ledger.attempts(mission_id)] == ["lost", "succeeded"]
    assert harness.ledger.plan_count(mission_id) == 1
    assert _alive([psutil.Process(b.pid)]), "the restarted service is still up"
    harness.check_ledger()
