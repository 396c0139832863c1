"""Two ``sarplan worker`` commands on one host, with the names they choose themselves (issue 19,
"Workers on one host share one name").

Each worker has a node name of its own, and a SIGTERM to one of them gives back only the mission
that worker runs: the other worker's mission goes on and succeeds with its first attempt. (With
one name for both, ``celery@HOST``, the shutdown released both missions and both started again.)
"""

from __future__ import annotations

import signal

import pytest

from tests.faults.harness import FINISHED, Harness, long_scenario
from tests.faults.procs import ApiServer, Worker, worker_node, worker_pid

pytestmark = pytest.mark.faults

START_S = 60.0  # from POST to running, worker start-up and a busy machine included
FINISH_S = 240.0  # both missions finish, one of them after the other on the remaining worker
FLEET = 7  # each mission plans for far longer than the release takes (about a second)


def test_a_sigterm_to_one_of_two_workers_on_a_host_releases_only_its_own_mission(harness: Harness) -> None:
    workers = [
        Worker(name, harness.env(), harness.dir / f"{name}.log", concurrency=1, default_name=True)
        for name in ("w1", "w2")
    ]
    api = ApiServer("api", harness.env(), harness.dir / "api.log")
    harness.start_together([*workers, api])
    names = [w.nodename for w in workers]
    assert len(set(names)) == 2, f"two workers on one host share a name: {names}"
    assert all(name.startswith("sarplan-") for name in names), names

    missions = [harness.submit(api, long_scenario(f"mission-{i}", fleet=FLEET)) for i in range(2)]
    rows = {m: harness.wait_running(m, timeout_s=START_S, min_trials=1) for m in missions}
    owner = {m: next(w for w in workers if w.nodename == worker_node(rows[m]["worker"])) for m in missions}
    assert owner[missions[0]] is not owner[missions[1]], "one child per worker: one mission each"

    stopped, going_on = missions
    other_pid = worker_pid(rows[going_on]["worker"])
    assert harness.ledger.status(going_on) == "running", "the other mission ended before the SIGTERM"
    owner[stopped].signal(signal.SIGTERM)

    code = owner[stopped].wait_exit(timeout_s=60)
    assert code is not None, f"the worker did not finish its warm shutdown\n{owner[stopped].log_tail()}"
    assert harness.ledger.attempts(stopped)[0]["outcome"] == "released"

    done = harness.wait_status(missions, FINISHED, timeout_s=FINISH_S)
    assert {row["status"] for row in done.values()} == {"succeeded"}, done
    kept = harness.ledger.attempts(going_on)
    assert [(a["attempt"], a["outcome"]) for a in kept] == [(1, "succeeded")], (
        f"the other worker's mission was given back too: {kept}"
    )
    assert worker_pid(kept[0]["worker"]) == other_pid
    handed = harness.ledger.attempts(stopped)
    assert [a["outcome"] for a in handed] == ["released", "succeeded"], handed
    assert worker_node(handed[1]["worker"]) == owner[going_on].nodename
    harness.check_ledger()
