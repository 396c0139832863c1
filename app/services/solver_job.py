"""What one mission asks the planner, as plain data that crosses a process boundary.

The planning process (a Celery pool process or an embedded child) reads the mission and makes a
:class:`PlanJob`; the solver process (app.services.solver_process) runs it with :func:`run_job`.
Everything in a job pickles: the stored documents as they are, the parent plan and the limits
as the planner's own pydantic models, the deadline as a ``time.monotonic()`` instant (Linux's
monotonic clock is the same in every process of a host).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from app.planner import (
    Plan,
    PlannerLimits,
    Scenario,
    SearchProgress,
    parse_profile,
    parse_replan,
    parse_scenario,
    plan_mission,
    plan_with_curves,
    replan_mission,
)


@dataclass(frozen=True)
class PlanJob:
    """One mission's planning: the stored documents and the service's limits."""

    scenario: dict[str, Any]
    profiles: list[dict[str, Any]]
    limits: PlannerLimits
    solver_time_limit_s: float
    solver_threads: int
    deadline: float
    """``time.monotonic()`` instant that ends the whole search (the mission's time budget)."""
    replan: dict[str, Any] | None = None
    parent: Plan | None = None
    """A replan's parent plan (required with ``replan``)."""
    curve_fleet_sizes: list[int] | None = None


def capped(scenario: Scenario, time_limit_s: float, threads: int) -> Scenario:
    """The scenario with its per-trial solver limit at most the service's, and the service's
    HiGHS thread count (fixed per process; see ``check_service_limits``)."""
    limit = min(scenario.solver.time_limit_s, time_limit_s)
    solver = scenario.solver.model_copy(update={"time_limit_s": limit, "threads": threads})
    return scenario.model_copy(update={"solver": solver})


def run_job(
    job: PlanJob,
    *,
    should_stop: Callable[[], bool],
    on_progress: Callable[[SearchProgress], None],
) -> Plan:
    """The plan of ``job``; raises the planner's SarplanError (PlanningCanceled with its trials
    when ``should_stop`` said so, PlanningTimeLimit past the deadline with no plan)."""
    scenario = capped(parse_scenario(job.scenario, job.limits), job.solver_time_limit_s, job.solver_threads)
    profiles = {profile.name: profile for profile in (parse_profile(doc) for doc in job.profiles)}
    if job.replan is not None:
        if job.parent is None:
            raise ValueError("a replan job needs its parent plan")
        return replan_mission(
            scenario,
            job.parent,
            parse_replan(job.replan),
            profiles=profiles,
            limits=job.limits,
            on_progress=on_progress,
            should_stop=should_stop,
            deadline=job.deadline,
        )
    if job.curve_fleet_sizes:  # a study's point with coverage curves
        return plan_with_curves(
            scenario,
            job.curve_fleet_sizes,
            profiles=profiles,
            limits=job.limits,
            on_progress=on_progress,
            should_stop=should_stop,
            deadline=job.deadline,
        )
    return plan_mission(
        scenario,
        profiles=profiles,
        limits=job.limits,
        on_progress=on_progress,
        should_stop=should_stop,
        deadline=job.deadline,
    )
