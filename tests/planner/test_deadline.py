"""The search's deadline, stop requests inside HiGHS, and HiGHS's per-process thread state.

A deadline ends the trial in progress with what it has: a plan ("feasible", time_limit_reached)
or PlanningTimeLimit, never "infeasible" and never SolverFailure. These tests assert outcome types
only; none measures elapsed time.
"""

from __future__ import annotations

import copy
import signal
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from app.planner import (
    PlannerLimits,
    PlanningCanceled,
    PlanningTimeLimit,
    SearchProgress,
    parse_scenario,
    plan_mission,
)
from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import build_instance
from app.planner.exact.flow_model import build_flow_model
from app.planner.exact.robot_model import build_model
from app.planner.exact.solver import SolveOptions, solve
from app.planner.exact.state_search import search
from app.planner.fleet.strategies import BUDGET_REACHED
from app.planner.heuristics.greedy import construct
from app.planner.types.stopping import DeadlineReached, Stopper, StopRequested
from bench.instances import grid_scenario
from tests.planner.invariants import check_plan
from tests.planner.test_energy_binding_regressions import FUZZ350
from tests.planner.test_exactness import CASES

CASES_BY_NAME = {data["name"]: data for data, _ in CASES}


class HostTimeLimit(Exception):
    """Stands for an exception the host raises asynchronously (Celery's soft time limit)."""


def _case(name: str, **solver: Any) -> dict[str, Any]:
    data = copy.deepcopy(CASES_BY_NAME[name])
    data["solver"].update(solver)
    return data


def _hard_model() -> tuple[Any, SolveOptions]:
    """t44-b365 with 3 robots in the paper formulation: HiGHS needs many seconds for it."""
    data = _case("t44-b365", formulation="paper")
    instance = build_instance(parse_scenario(data))
    return build_model(instance, 3, exploration_bound(instance)), SolveOptions(time_limit_s=600)


def test_a_past_deadline_raises_time_limit_with_the_bound_trials() -> None:
    data = _case("t43-b285")  # R = 1 and 2 fall to counting bounds; R = 3 needs solver work
    with pytest.raises(PlanningTimeLimit) as info:
        plan_mission(parse_scenario(data), deadline=time.monotonic() - 1.0)
    assert [t.outcome for t in info.value.trials] == ["infeasible_by_bound", "infeasible_by_bound"]


def test_a_deadline_during_a_trial_returns_the_best_plan_so_far(monkeypatch: pytest.MonkeyPatch) -> None:
    # t44-b365 with the state search disabled: the quick greedy pass finds a plan for 3 robots,
    # and the deadline passes once the trial for 3 robots starts. A fake clock decides when, so
    # the answer does not depend on how fast this machine solves the exact models.
    from app.planner.types import stopping

    data = _case("t44-b365")
    limits = PlannerLimits(exhaustive_max_states=0)
    now = [0.0]
    monkeypatch.setattr(stopping.time, "monotonic", lambda: now[0])

    def progress(event: SearchProgress) -> None:
        if event.trying_fleet_size is not None:
            now[0] = 10.0  # past the deadline from here on

    plan = plan_mission(parse_scenario(data), limits=limits, deadline=1.0, on_progress=progress)
    assert plan.time_limit_reached is True
    assert plan.feasible and plan.fleet_size == 3 and plan.status == "feasible"
    assert plan.trials[-1].outcome == "feasible"
    assert plan.trials[-1].reason.endswith(f"not proven optimal ({BUDGET_REACHED})")
    assert "time budget was reached" in plan.message
    check_plan(plan, data)


def test_a_deadline_inside_a_model_build_ends_the_search() -> None:
    # The paper formulation on 20 x 20 cells: its RP model for 5 robots takes a minute to build;
    # the deadline passes inside the build and the trial ends without a solve.
    data = grid_scenario("20x20", 20, 20, 60, obstacle_fraction=0.1, seed=21, formulation="paper")
    with pytest.raises(PlanningTimeLimit) as info:
        # Its 10-robot model (182,506 binaries) is above the default size limits: allow it here.
        limits = PlannerLimits(max_model_binaries=1_000_000, max_model_terms=100_000_000)
        plan_mission(parse_scenario(data), limits=limits, deadline=time.monotonic() + 1.0)
    last = info.value.trials[-1]
    assert last.outcome == "unknown" and last.solver is None
    assert last.reason == f"{BUDGET_REACHED} with neither a plan nor a proof of infeasibility"
    assert all(t.outcome == "infeasible_by_bound" for t in info.value.trials[:-1])


@pytest.mark.parametrize(
    ("builder", "side"), [(build_model, 8), (build_flow_model, 16)], ids=["per-robot", "flow"]
)
def test_model_builders_poll_inside_their_families(builder: Any, side: int) -> None:
    instance = build_instance(parse_scenario(grid_scenario("grid", side, side, 20, available=3)))
    bound = exploration_bound(instance)
    polls = 0

    def count() -> bool:
        nonlocal polls
        polls += 1
        return False

    builder(instance, 3, bound, "completion", Stopper(should_stop=count))
    assert polls > 20  # a dozen between families at most: the others are inside them
    seen = 0

    def stop_halfway() -> bool:
        nonlocal seen
        seen += 1
        return seen >= polls // 2

    with pytest.raises(StopRequested):
        builder(instance, 3, bound, "completion", Stopper(should_stop=stop_halfway))
    with pytest.raises(DeadlineReached):
        builder(instance, 3, bound, "completion", Stopper(deadline=time.monotonic() - 1.0))


def test_the_greedy_past_its_deadline_makes_one_run_of_stays() -> None:
    instance = build_instance(parse_scenario(_case("t43-b285")))
    built = construct(instance, 3, max_restarts=64, stop=Stopper(deadline=time.monotonic() - 1.0))
    assert built.runs == 1
    assert all(path == [instance.start] * instance.instants for path in built.paths)


def test_the_state_search_past_its_deadline_gives_up() -> None:
    instance = build_instance(parse_scenario(FUZZ350))
    assert search(instance, 3, goal="coverage", stop=Stopper(deadline=time.monotonic() - 1.0)) is None
    with pytest.raises(StopRequested):
        search(instance, 3, goal="coverage", stop=Stopper(should_stop=lambda: True))


def test_a_solve_stopped_by_the_deadline_is_an_outcome() -> None:
    model, options = _hard_model()
    outcome = solve(model, options, 0.0, stop=Stopper(deadline=time.monotonic() + 0.5))
    assert outcome.stopped_by == "deadline"
    assert outcome.status in ("stopped_feasible", "stopped_no_solution")


def test_an_exception_raised_by_should_stop_inside_highs_is_raised_after_the_run() -> None:
    model, options = _hard_model()
    threads: list[str] = []

    def should_stop() -> bool:
        # Polled before and during the translation and by the waiting thread too: raise only
        # from HiGHS's own thread, inside its interrupt callback.
        threads.append(threading.current_thread().name)
        if threads[-1] == "sarplan-highs":
            raise HostTimeLimit("soft time limit")
        return False

    with pytest.raises(HostTimeLimit):
        solve(model, options, 0.0, stop=Stopper(should_stop=should_stop))
    # The exception came from HiGHS's thread (the waiting thread may still poll once after it, on
    # a busy machine, so it need not be the last call).
    assert "sarplan-highs" in threads
    small = _small_model()
    assert solve(small, options, 0.0).status == "optimal"  # HiGHS is usable afterwards


@pytest.fixture
def alarm() -> Iterator[None]:
    def raise_host_limit(signum: int, frame: Any) -> None:
        raise HostTimeLimit("soft time limit")

    previous = signal.signal(signal.SIGALRM, raise_host_limit)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def test_an_exception_a_signal_handler_raises_during_a_solve_is_raised_after_the_run(alarm: None) -> None:
    """Celery raises SoftTimeLimitExceeded from a signal handler, wherever the main thread is."""
    model, options = _hard_model()
    signal.setitimer(signal.ITIMER_REAL, 0.5)
    with pytest.raises(HostTimeLimit):
        solve(model, options, 0.0)
    assert solve(_small_model(), options, 0.0).status == "optimal"


def test_a_stop_request_inside_highs_cancels_the_search() -> None:
    data = _case("t44-b365", formulation="paper")

    def from_highs_only() -> bool:
        return threading.current_thread().name == "sarplan-highs"

    with pytest.raises(PlanningCanceled) as info:
        plan_mission(parse_scenario(data), should_stop=from_highs_only)
    assert [t.outcome for t in info.value.trials][:2] == ["infeasible_by_bound", "infeasible_by_bound"]


def _small_model() -> Any:
    instance = build_instance(parse_scenario(_case("w33-ring-e07")))
    return build_model(instance, 2, exploration_bound(instance))


def test_solves_with_1_then_2_then_1_threads_in_one_process() -> None:
    """HiGHS's thread scheduler is global to the process; a change of thread count used to end
    the next solve with "Not Set"."""
    answers = []
    for threads in (1, 2, 1):
        data = _case("w33-ring-e07", formulation="paper", threads=threads)
        plan = plan_mission(parse_scenario(data))
        answers.append((plan.status, plan.fleet_size, plan.completion_epochs))
    assert answers == [("optimal", 2, 3)] * 3


def _pocket_case() -> dict[str, Any]:
    """bench/frontier_cases.py's t1-27: 19 free cells, 18 reachable, K = 19 (ERR 100%), so every
    fleet size falls to the reach bound at once; 5 robots with 3 exploring moves each explore at
    most 16 cells, which the coverage stage's exact models then work on."""
    from bench.frontier_cases import _t1

    return _t1(27).scenario


def test_the_coverage_of_an_infeasible_mission_has_its_own_time_limit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Once every fleet size is ruled out, the best-effort plan of all TFS robots gets
    # solver.coverage_time_limit_s after its constructive plan. A fake clock that moves 0.5 s a
    # reading from then on passes that limit before any exact model: the answer stays a proven
    # "infeasible" (not time_limit_reached), with the constructive plan and the counting bound.
    from app.planner.fleet import strategies
    from app.planner.types import stopping

    data = _pocket_case()
    data["solver"] = {"coverage_time_limit_s": 1.0}
    now = [0.0]
    ticking = [False]

    def clock() -> float:
        if ticking[0]:
            now[0] += 0.5
        return now[0]

    monkeypatch.setattr(stopping.time, "monotonic", clock)
    solved: list[str] = []
    flow = strategies.solve_flow_model

    def spy(*args: Any, **kwargs: Any) -> Any:
        solved.append("flow")
        return flow(*args, **kwargs)

    monkeypatch.setattr(strategies, "solve_flow_model", spy)

    def progress(event: SearchProgress) -> None:
        if len(event.trials) == 5:
            ticking[0] = True  # every fleet size decided: the coverage stage comes next

    plan = plan_mission(parse_scenario(data), on_progress=progress)
    assert plan.status == "infeasible" and not plan.time_limit_reached
    assert [t.outcome for t in plan.trials] == ["infeasible_by_bound"] * 5
    assert solved == []  # the coverage time limit passed before the flow relaxation
    assert plan.max_explorable_fraction is not None and plan.max_explorable_fraction_upper_bound is not None
    assert 1 / 19 < plan.max_explorable_fraction <= plan.max_explorable_fraction_upper_bound
    assert plan.max_explorable_fraction_upper_bound <= 16 / 19 + 1e-9  # the energy bound
    assert "time budget" not in plan.message
    check_plan(plan, data)


def test_the_search_deadline_still_bounds_the_coverage_stage(monkeypatch: pytest.MonkeyPatch) -> None:
    # The search's deadline passing during the coverage stage is reported as such.
    from app.planner.types import stopping

    data = _pocket_case()
    data["solver"] = {"coverage_time_limit_s": 1000.0}
    now = [0.0]
    monkeypatch.setattr(stopping.time, "monotonic", lambda: now[0])

    def progress(event: SearchProgress) -> None:
        if len(event.trials) == 5:
            now[0] = 100.0

    plan = plan_mission(parse_scenario(data), on_progress=progress, deadline=50.0)
    assert plan.status == "infeasible" and plan.time_limit_reached
    assert "time budget was reached" in plan.message
    check_plan(plan, data)
