"""Workers that die or are stopped mid-mission (issue 7, faults 1-4 and the mission that kills
its worker every time). PostgreSQL and Redis stay up; the module shares one private cluster and
one private Redis, each test gets its own database and queue.

Bounds (short settings of tests/faults/harness.py, slack SLACK_S): a dead worker's mission runs
again within lease + reconcile + slack; a mission whose process dies on every attempt is failed
(worker-lost) within max_attempts x (lease + reconcile + slack) of the first kill.
"""

from __future__ import annotations

import signal
import time

import pytest

from tests.faults.harness import FINISHED, Harness, long_scenario, quick_scenario
from tests.faults.procs import Worker, worker_node, worker_pid

pytestmark = pytest.mark.faults

START_S = 60.0  # from POST to running, worker start-up and a busy machine included
FINISH_S = 180.0  # a test's timeout for its missions to finish once recovered (not a bound)
# Handed-over missions must outlast the release (about a second) by far, so it cannot finish first.
HANDOVER_FLEET = 7


def test_a_killed_pool_child_s_mission_runs_again_and_a_mission_killing_every_child_fails(
    harness: Harness,
) -> None:
    """kill -9 of the pool child solving a mission: the mission runs again on another child of
    the same worker and succeeds. A mission whose child is killed on each of its attempts ends
    ``failed`` with worker-lost after its last attempt, within its bound."""
    bounds = harness.bounds
    (worker,), api = harness.start_with_api("w1", concurrency=3)
    victim = harness.submit(api, long_scenario("victim"))
    killer = harness.submit(api, long_scenario("killer", fleet=16))
    timeline = harness.watch(victim, killer)

    harness.wait_running(victim, timeout_s=START_S, min_trials=5)
    harness.wait_running(killer, timeout_s=START_S)
    victim_pid = harness.signal_mission_process(victim, signal.SIGKILL)
    victim_killed = time.monotonic()

    kills: list[float] = []
    killed_pid: int | None = None
    for attempt in range(1, bounds.max_attempts + 1):
        harness.wait_running(
            killer,
            timeout_s=START_S if attempt == 1 else bounds.dead_worker_s,
            not_pid=killed_pid,
            what=f"the killer mission, attempt {attempt}",
        )
        killed_pid = harness.signal_mission_process(killer, signal.SIGKILL)
        kills.append(time.monotonic())

    ended = harness.wait_status(killer, FINISHED, timeout_s=bounds.dead_worker_s)
    assert time.monotonic() - kills[0] <= bounds.killer_s, timeline.text(killer, kills[0])
    final = ended[killer]
    assert final["status"] == "failed", final
    assert final["error"]["type"] == "urn:sarplan:problem:worker-lost", final["error"]
    attempts = harness.ledger.attempts(killer)
    assert [a["outcome"] for a in attempts] == ["lost"] * bounds.max_attempts, attempts

    timeline.wait_first(
        victim,
        after=victim_killed,
        where=lambda s: s.status == "running" and s.pid not in (None, victim_pid),
        within_s=bounds.dead_worker_s,
        what="the victim running again",
    )
    done = harness.wait_status(victim, FINISHED, timeout_s=FINISH_S)
    assert done[victim]["status"] == "succeeded", done
    attempts = harness.ledger.attempts(victim)
    assert [a["outcome"] for a in attempts] == ["lost", "succeeded"], attempts
    assert worker_pid(attempts[0]["worker"]) == victim_pid
    assert worker_node(attempts[1]["worker"]) == worker.nodename
    assert worker_pid(attempts[1]["worker"]) != victim_pid

    assert worker.alive(), "the worker's main process survives its children's deaths"
    assert len(worker.pool_children()) == 3, "the pool replaces killed children"
    harness.check_ledger()


def test_kill_9_of_the_whole_worker_then_a_new_worker_finishes_every_mission(harness: Harness) -> None:
    """The worker's main process and its children die at once with two missions running and one
    waiting in Redis; a new worker starts. The two running missions run again within the bound
    (their leases expire, a reconciler queues and sends them), the waiting one is consumed, and
    all three succeed exactly once."""
    bounds = harness.bounds
    (first,), api = harness.start_with_api("w1", concurrency=2)
    running = [harness.submit(api, long_scenario(f"running-{i}")) for i in range(2)]
    for mission_id in running:
        harness.wait_running(mission_id, timeout_s=START_S, min_trials=5)
    waiting = harness.submit(api, quick_scenario("waiting"))
    timeline = harness.watch(*running, waiting)
    assert harness.ledger.status(waiting) == "queued"
    pids = {mission_id: harness.mission_pid(mission_id) for mission_id in running}

    first.kill()
    killed = time.monotonic()
    assert not first.group_pids(), "kill -9 of the worker leaves none of its processes"
    second = harness.start_worker("w2", concurrency=2)

    for mission_id in running:
        timeline.wait_first(
            mission_id,
            after=killed,
            where=lambda s, m=mission_id: s.status == "running" and s.pid not in (None, pids[m]),  # type: ignore[misc]
            within_s=bounds.dead_worker_s,
            what=f"mission {mission_id} running again",
        )
    done = harness.wait_status([*running, waiting], FINISHED, timeout_s=FINISH_S)
    assert {row["status"] for row in done.values()} == {"succeeded"}, {
        k: v["status"] for k, v in done.items()
    }
    for mission_id in running:
        assert worker_node(done[mission_id]["worker"]) == second.nodename, done[mission_id]
    for mission_id in running:
        outcomes = [a["outcome"] for a in harness.ledger.attempts(mission_id)]
        assert outcomes == ["lost", "succeeded"], (outcomes, timeline.text(mission_id, killed))
    assert [a["outcome"] for a in harness.ledger.attempts(waiting)] == ["succeeded"]
    harness.check_ledger()


def _owner_and_other(
    harness: Harness, mission_id: str, workers: list[Worker]
) -> tuple[Worker, list[Worker], int]:
    """The worker running the mission (once it has a few trials), the others, and the pid."""
    row = harness.wait_running(mission_id, timeout_s=START_S, min_trials=5)
    node = worker_node(row["worker"])
    owner = next(w for w in workers if w.nodename == node)
    others = [w for w in workers if w is not owner]
    pid = worker_pid(row["worker"])
    assert pid is not None
    return owner, others, pid


def test_warm_shutdown_then_container_stop_hand_the_mission_over(harness: Harness) -> None:
    """Three workers of one child each. (1) SIGTERM to the main process of the worker solving
    the mission (warm shutdown): the mission is released (attempt outcome ``released``, not
    counted against max_attempts), that worker exits, another one takes the mission over.
    (2) A container stop of that worker: SIGTERM, then SIGKILL of everything left 10 s later;
    the mission runs on the third worker within 10 s + lease + reconcile + slack. It then
    succeeds, once."""
    bounds = harness.bounds
    workers, api = harness.start_with_api("w1", "w2", "w3", concurrency=1)
    mission_id = harness.submit(api, long_scenario("handed-over", fleet=HANDOVER_FLEET))

    # (1) warm shutdown
    first, rest, pid = _owner_and_other(harness, mission_id, workers)
    first.signal(signal.SIGTERM)
    stopped = time.monotonic()
    harness.wait_running(
        mission_id, timeout_s=bounds.dead_worker_s, not_pid=pid, what="the released mission on another worker"
    )
    code = first.wait_exit(timeout_s=max(1.0, 30 - (time.monotonic() - stopped)))
    assert code is not None, f"the worker did not finish its warm shutdown\n{first.log_tail()}"
    attempts = harness.ledger.attempts(mission_id)
    assert [a["outcome"] for a in attempts] == ["released", None], attempts
    assert worker_node(attempts[0]["worker"]) == first.nodename
    assert harness.mission(mission_id)["attempt"] == 1, "a released attempt does not count"

    # (2) container stop of the worker that took it over
    second, (third,), pid = _owner_and_other(harness, mission_id, rest)
    second.signal(signal.SIGTERM)
    stopped = time.monotonic()
    if second.wait_exit(timeout_s=10) is None:
        second.kill()
    assert not second.group_pids(), "nothing of the stopped worker is left"
    back = harness.wait_running(
        mission_id,
        timeout_s=max(1.0, 10 + bounds.dead_worker_s - (time.monotonic() - stopped)),
        not_pid=pid,
        what="the mission on the third worker",
    )
    assert worker_node(back["worker"]) == third.nodename, back

    done = harness.wait_status(mission_id, FINISHED, timeout_s=FINISH_S)
    assert done[mission_id]["status"] == "succeeded", done
    outcomes = [a["outcome"] for a in harness.ledger.attempts(mission_id)]
    assert outcomes in (["released", "released", "succeeded"], ["released", "lost", "succeeded"]), outcomes
    harness.check_ledger()
