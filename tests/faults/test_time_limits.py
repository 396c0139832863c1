"""Time limits (issue 7, fault 9), with a worker whose limits are short: solver 2 s per trial,
mission budget 5 s, Celery soft limit 14 s, hard limit 16 s.

- A stuck solver (its pool child SIGSTOPped) is recovered: the mission runs again on another
  child (or ends with a reason) within lease + reconcile + slack, and Celery's hard limit kills
  the stopped child within hard limit + slack of its claim.
- A search longer than the mission budget ends with a time-limit reason (failed with
  urn:sarplan:problem:planning-time-limit, or succeeded with ``time_limit_reached``), never a
  solver failure, before the soft limit (so the planner's budget did it, not Celery's backstop),
  and the child that ran it lives on.
"""

from __future__ import annotations

import signal
import time
from typing import Any

import psutil
import pytest

from tests.faults.harness import FINISHED, SLACK_S, Harness, long_scenario
from tests.faults.procs import as_utc, wait_until, worker_pid

pytestmark = pytest.mark.faults

LIMITS: dict[str, float] = {
    "SOLVER_TIME_LIMIT_S": 2,
    "MISSION_TIME_LIMIT_S": 5,
    "TASK_SOFT_TIME_LIMIT_S": 14,
    "TASK_TIME_LIMIT_S": 16,
    "BROKER_VISIBILITY_TIMEOUT_S": 60,
}
TIME_LIMIT = "urn:sarplan:problem:planning-time-limit"


def _ended_for_time(harness: Harness, mission_id: str, row: dict[str, Any]) -> None:
    """Failed with the planning time limit, or succeeded with a plan that says it stopped."""
    if row["status"] == "failed":
        assert row["error"]["type"] == TIME_LIMIT, row["error"]
        return
    assert row["status"] == "succeeded", row
    plan = harness.ledger.plan_document(mission_id)
    assert plan is not None and plan.get("time_limit_reached") is True, plan


def test_a_stuck_solver_is_killed_by_the_hard_limit_and_a_long_search_stops_at_its_budget(
    harness: Harness,
) -> None:
    bounds = harness.bounds
    (worker,), api = harness.start_with_api("w1", concurrency=3, **LIMITS)
    stuck = harness.submit(api, long_scenario("stuck", fleet=16))
    budget = harness.submit(api, long_scenario("over-budget", fleet=16))
    timeline = harness.watch(stuck, budget)

    harness.wait_running(stuck, timeout_s=60, min_trials=1)
    harness.wait_running(budget, timeout_s=60)
    budget_pid = harness.mission_pid(budget)
    claimed = as_utc(harness.mission(stuck)["started_at"])
    stuck_pid = harness.signal_mission_process(stuck, signal.SIGSTOP)
    stopped = time.monotonic()

    # Recovered: running on another child, or already ended (its rerun has a 5 s budget).
    def recovered() -> bool:
        row = harness.mission(stuck)
        pid = worker_pid(row.get("worker"))
        return row["status"] in FINISHED or (row["status"] == "running" and pid not in (None, stuck_pid))

    wait_until(
        recovered,
        timeout_s=bounds.dead_worker_s,
        message=lambda: f"the stuck mission to be recovered: {timeline.text(stuck, stopped)}",
    )

    # Celery's hard limit kills the stopped child.
    assert claimed is not None
    hard_deadline = LIMITS["TASK_TIME_LIMIT_S"] + SLACK_S - (time.time() - claimed.timestamp())

    def gone() -> bool:
        try:
            return psutil.Process(stuck_pid).status() == psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return True

    wait_until(
        gone, timeout_s=max(1.0, hard_deadline), message=f"the hard time limit to kill child {stuck_pid}"
    )
    assert "Hard time limit" in worker.log.read_text(errors="replace"), worker.log_tail()

    done = harness.wait_status([stuck, budget], FINISHED, timeout_s=120)
    row = done[stuck]
    assert row["status"] in ("succeeded", "failed"), row
    if row["status"] == "failed":
        assert row["error"] and row["error"]["type"], row
    attempts = harness.ledger.attempts(stuck)
    assert attempts[0]["outcome"] == "lost" and worker_pid(attempts[0]["worker"]) == stuck_pid, attempts
    assert len(attempts) >= 2, attempts

    # The search over its budget.
    row = done[budget]
    _ended_for_time(harness, budget, row)
    assert not (row.get("error") or {}).get("type", "").endswith("solver-failure"), row
    (attempt,) = harness.ledger.attempts(budget)
    took = (as_utc(attempt["finished_at"]) - as_utc(attempt["claimed_at"])).total_seconds()  # type: ignore[operator]
    assert took < LIMITS["TASK_SOFT_TIME_LIMIT_S"], f"the budget of 5 s took {took:.1f} s"
    assert worker_pid(attempt["worker"]) == budget_pid
    assert psutil.pid_exists(budget_pid) and budget_pid in worker.pool_children(), "the child is not killed"
    harness.check_ledger()
