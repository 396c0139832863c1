"""The solver process (app.services.solver_process and solver_supervisor): the same answers as
the planner in the calling process, errors that keep their fields, a cooperative stop that keeps
the planner's trials, and a process that dies with its parent."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Iterator
from typing import Any

import psutil
import pytest

from app.config import Settings
from app.planner import InvalidScenarioError, PlanningCanceled, builtin_profiles
from app.services.solver_job import PlanJob, run_job
from app.services.solver_supervisor import SolverPool, SolverProcess
from tests.conftest import slow_scenario, small_scenario
from tests.faults.harness import long_scenario


def _job(scenario: dict[str, Any], **changes: Any) -> PlanJob:
    settings = Settings()
    profile = builtin_profiles()[scenario["fleet"]["profile"]]
    fields: dict[str, Any] = {
        "scenario": scenario,
        "profiles": [profile.model_dump(mode="json")],
        "limits": settings.planner_limits,
        "solver_time_limit_s": settings.solver_time_limit_s,
        "solver_threads": settings.solver_threads,
        "deadline": time.monotonic() + 600,
        **changes,
    }
    return PlanJob(**fields)


def _untimed(value: Any) -> Any:
    """A plan document without its measured seconds (they differ between any two runs)."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if not k.endswith("time_s")}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


@pytest.fixture
def solver() -> Iterator[SolverProcess]:
    process = SolverProcess("WARNING")
    yield process
    process.close()


SCENARIOS = {
    "small": small_scenario(),
    "small-three-robots": small_scenario(fleet={"profile": "wheeled", "available": 3}, exploration_rate=0.9),
    "maze-six-robots": long_scenario("maze", fleet=6),
}


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_solver_process_plans_what_the_planner_plans_in_process(name: str, solver: SolverProcess) -> None:
    job = _job(SCENARIOS[name])
    here = run_job(job, should_stop=lambda: False, on_progress=lambda _: None)
    there = solver.run(job, should_stop=lambda: False, on_progress=lambda _: None)
    assert not isinstance(there, Exception), there
    assert _untimed(there.model_dump(mode="json")) == _untimed(here.model_dump(mode="json"))
    assert solver.alive(), "a solver process is kept after a plan"


def test_errors_come_back_with_their_fields(solver: SolverProcess) -> None:
    bad = small_scenario(cell_size_m=-1)
    with pytest.raises(InvalidScenarioError) as here:
        run_job(_job(bad), should_stop=lambda: False, on_progress=lambda _: None)
    there = solver.run(_job(bad), should_stop=lambda: False, on_progress=lambda _: None)
    assert type(there) is InvalidScenarioError
    assert there.issues == here.value.issues and there.detail == here.value.detail
    assert solver.alive()


def test_a_stop_between_trials_keeps_the_planners_trials(solver: SolverProcess) -> None:
    """Stopped once the fourth trial is reported (the counting bounds rule out fleet sizes 1-6
    at once, then each HiGHS trial takes seconds): the planner's own PlanningCanceled comes
    back with the trials so far, and the process stays usable."""
    reported: list[int] = []
    stop = threading.Event()

    def progress(value: Any) -> None:
        reported.append(len(value.trials))
        if len(value.trials) >= 4:
            stop.set()

    outcome = solver.run(_job(slow_scenario()), should_stop=stop.is_set, on_progress=progress)
    assert isinstance(outcome, PlanningCanceled), outcome
    assert len(outcome.trials) >= 4
    assert [t.fleet_size for t in outcome.trials[:4]] == [1, 2, 3, 4]
    assert solver.usable or not solver.alive()


def test_a_pool_replaces_its_solver_after_max_jobs() -> None:
    pool = SolverPool(max_jobs=2, max_memory_mb=100_000, log_level="WARNING")
    pids = []
    try:
        for _ in range(3):
            with pool.acquire() as solver:
                pids.append(solver.pid)
                outcome = solver.run(
                    _job(small_scenario()), should_stop=lambda: False, on_progress=lambda _: None
                )
                assert not isinstance(outcome, Exception), outcome
    finally:
        pool.close()
    assert pids[0] == pids[1] != pids[2]
    assert not psutil.pid_exists(pids[0]) or psutil.Process(pids[0]).status() == psutil.STATUS_ZOMBIE


PARENT = textwrap.dedent(
    """
    import sys, threading
    from app.services.solver_supervisor import SolverProcess
    def start():
        solver = SolverProcess("WARNING")
        sys.stdout.write(f"{solver.pid}\\n")
        sys.stdout.flush()
    # From another thread than the main one (as embedded children do): no parent-death signal
    # then, the end of the control connection must do.
    thread = threading.Thread(target=start) if sys.argv[1] == "thread" else None
    (thread.start(), thread.join()) if thread else start()
    sys.stdin.readline()
    """
)


@pytest.mark.parametrize("where", ["main", "thread"])
def test_a_solver_process_dies_with_its_parent(where: str) -> None:
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, where], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert parent.stdout is not None and parent.stdin is not None
    pid = int(parent.stdout.readline())
    assert psutil.pid_exists(pid)
    parent.kill()
    parent.wait(timeout=60)
    deadline = time.monotonic() + 60
    while psutil.pid_exists(pid) and time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                break
        except psutil.NoSuchProcess:
            break
        time.sleep(0.1)
    alive = psutil.pid_exists(pid) and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    assert not alive, f"solver process {pid} outlived its parent"


def test_an_exception_in_the_planning_process_kills_the_solver_process(solver: SolverProcess) -> None:
    """Celery's soft time limit raises SoftTimeLimitExceeded wherever the planning process is,
    perhaps in the middle of reading a message: the solver process is killed, the error goes on."""

    class SoftLimit(Exception):
        pass

    def progress(_: Any) -> None:
        raise SoftLimit

    with pytest.raises(SoftLimit):
        solver.run(_job(slow_scenario()), should_stop=lambda: False, on_progress=progress)
    assert not solver.alive()
    assert not psutil.pid_exists(solver.pid) or psutil.Process(solver.pid).status() == psutil.STATUS_ZOMBIE


def test_the_solver_process_runs_at_the_planner_nice_level() -> None:
    """SARPLAN_PLANNER_NICE: the solver process gives way to the API's answers on a shared host
    (its niceness is the setting's above this process's own); the pool passes it on."""
    own = psutil.Process().nice()
    pool = SolverPool(max_jobs=5, max_memory_mb=100_000, log_level="WARNING", nice=7)
    try:
        with pool.acquire() as solver:
            pid = solver.pid
            assert solver.run(_job(small_scenario()), should_stop=lambda: False, on_progress=lambda _: None)
            # The process sets its niceness first thing; it has once it answered a job.
            assert psutil.Process(pid).nice() == min(19, own + 7)
    finally:
        pool.close()
    assert Settings().planner_nice == 0  # opt-in: a niced planner starves beside busy work
