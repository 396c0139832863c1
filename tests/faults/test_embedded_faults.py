"""Two embedded API processes (``sarplan serve``, no broker) on one SQLite file (issue 7, fault
10): missions posted to either are each planned exactly once; when one process is killed with
SIGKILL mid-solve, its missions are finished by the other.

- SIGKILL of the API process alone: its planning children exit (they watch their parent, issue
  19); every mission it had is finished exactly once, by the other process.
- SIGKILL of the API process and its children (its whole process group, as a container kill
  does): the running mission is taken over by the other process within lease + reconcile + slack.
"""

from __future__ import annotations

import os
import signal

import pytest

from tests.faults.harness import FINISHED, Harness, long_scenario, quick_scenario
from tests.faults.procs import ApiServer, wait_until, worker_pid

pytestmark = pytest.mark.faults

EMBEDDED = {"EMBEDDED_WORKERS": 1}


def _owner(apis: list[ApiServer], pid: int | None) -> ApiServer | None:
    for api in apis:
        if pid in {child.pid for child in api.descendants()}:
            return api
    return None


def test_two_embedded_processes_on_one_sqlite_file(embedded_harness: Harness) -> None:
    harness = embedded_harness
    bounds = harness.bounds
    a = ApiServer("a", harness.env(embedded=True, **EMBEDDED), harness.dir / "a.log")
    b = ApiServer("b", harness.env(embedded=True, **EMBEDDED), harness.dir / "b.log")
    harness.start_together([a, b])

    # Both serve: each mission is planned once, by one of them.
    both = [harness.submit(api, quick_scenario(f"{api.name}-quick-{i}")) for api in (a, b) for i in range(4)]
    done = harness.wait_status(both, FINISHED, timeout_s=180)
    assert {row["status"] for row in done.values()} == {"succeeded"}, done
    for mission_id in both:
        assert [x["outcome"] for x in harness.ledger.attempts(mission_id)] == ["succeeded"]

    # SIGKILL of the API process alone while its planning process solves a mission and another
    # mission waits for it: the planning process exits, and b finishes both exactly once.
    running = harness.submit(a, long_scenario("a-running"))
    row = harness.wait_running(running, timeout_s=60)
    assert _owner([a], worker_pid(row["worker"])) is a, row
    waiting = harness.submit(a, quick_scenario("a-waiting"))
    os.kill(a.pid, signal.SIGKILL)
    done = harness.wait_status([running, waiting], FINISHED, timeout_s=180)
    assert {row["status"] for row in done.values()} == {"succeeded"}, done
    wait_until(
        lambda: not a.group_pids(),
        timeout_s=60,
        message=lambda: f"the orphaned planning process of the killed API to exit: {a.group_pids()}",
    )

    # SIGKILL of an API process with its planning process, mid-solve (a container kill): the
    # other one takes the mission over within lease + reconcile + slack.
    c = harness.start_api("c", embedded=True, **EMBEDDED)
    mission_id = harness.submit(c, long_scenario("c-running"))
    row = harness.wait_running(mission_id, timeout_s=60, min_trials=5)
    pid = worker_pid(row["worker"])
    # Either process may have run it (b re-sends a mission that c had not taken in time).
    victim = _owner([b, c], pid)
    assert victim is not None, f"{row['worker']} is a child of neither process"
    survivor = c if victim is b else b
    victim.kill()
    back = harness.wait_running(
        mission_id, timeout_s=bounds.dead_worker_s, not_pid=pid, what="the mission in the surviving process"
    )
    assert _owner([survivor], worker_pid(back["worker"])) is survivor, back
    done = harness.wait_status(mission_id, FINISHED, timeout_s=180)
    assert done[mission_id]["status"] == "succeeded", done
    assert [x["outcome"] for x in harness.ledger.attempts(mission_id)] == ["lost", "succeeded"]
    harness.check_ledger()
