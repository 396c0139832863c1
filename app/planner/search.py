"""The fleet search: Algorithm 1 of the paper, with proofs kept honest.

R = 1, 2, ... TFS: the first R whose RP(T, R, kappa) is feasible is the answer. A fleet size is
ruled out either by a counting bound (:mod:`app.planner.bounds`) or by the solver's proof of
infeasibility. A trial stopped by its time limit without a solution is "unknown": the search goes
on to R + 1 (feasibility is monotone in R), but the answer is then not proven minimal.

Two formulations decide a trial (``solver.formulation``):
- "paper": the RP MILP for every fleet size not ruled out by a bound (the reference);
- "default": the constructive plan first; if it meets the counting lower bound on completion it
  is optimal with no MILP; otherwise the MILP, started from the constructive plan, closes the gap
  when it is small enough (``PlannerLimits.max_exact_binaries``), else the gap is reported.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from app.planner.bounds import describe_infeasibility, exploration_bound
from app.planner.errors import PlanningCanceled
from app.planner.instance import build_instance, check_model_size
from app.planner.limits import PlannerLimits
from app.planner.plan import Plan, Trial
from app.planner.plan_builder import Solution, assemble_plan
from app.planner.profiles import EnergyProfile
from app.planner.scenario import Scenario
from app.planner.stopping import StopCallback
from app.planner.trials import best_coverage, default_trial, paper_trial


@dataclass(frozen=True)
class SearchProgress:
    """Reported before each trial and after each one."""

    trying_fleet_size: int | None
    trials: list[Trial] = field(default_factory=list)


ProgressCallback = Callable[[SearchProgress], None]


def validate_scenario(
    scenario: Scenario,
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
) -> None:
    """Every check that needs more than one field (raises InvalidScenarioError)."""
    limits = limits or PlannerLimits()
    instance = build_instance(scenario, profiles=profiles, limits=limits)
    if scenario.solver.formulation == "paper":
        check_model_size(instance, limits)


def plan_mission(
    scenario: Scenario,
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
    on_progress: ProgressCallback | None = None,
    should_stop: StopCallback | None = None,
) -> Plan:
    """Find the minimum fleet meeting ERR within TRT, and its plan (Algorithm 1)."""
    started = time.perf_counter()
    limits = limits or PlannerLimits()
    instance = build_instance(scenario, profiles=profiles, limits=limits)
    if scenario.solver.formulation == "paper":
        check_model_size(instance, limits)
    bound = exploration_bound(instance)
    k = instance.required_cells
    last = instance.instants - 1
    trials: list[Trial] = []

    def report(trying: int | None) -> None:
        if on_progress is not None:
            on_progress(SearchProgress(trying, list(trials)))

    def stop_now() -> bool:
        return should_stop is not None and should_stop()

    def check_stop() -> None:
        if stop_now():
            raise PlanningCanceled("planning was canceled", trials=list(trials))

    answer: Solution | None = None
    for robots in range(1, instance.fleet_available + 1):
        check_stop()
        if bound.max_explored(robots, last) < k:
            trials.append(
                Trial(
                    fleet_size=robots,
                    outcome="infeasible_by_bound",
                    reason=describe_infeasibility(bound, instance, robots),
                )
            )
            report(None)
            continue
        report(robots)
        if scenario.solver.formulation == "paper":
            trial, solution = paper_trial(instance, robots, bound, stop_now)
        else:
            trial, solution = default_trial(instance, robots, bound, limits, stop_now)
        check_stop()
        trials.append(trial)
        report(None)
        if solution is not None:
            answer = solution
            break

    best_effort: Solution | None = None
    coverage_bound: int | None = None
    if answer is None:
        check_stop()
        best_effort, coverage_bound = best_coverage(instance, bound, limits, stop_now)
        check_stop()
    return assemble_plan(
        instance,
        trials,
        answer,
        best_effort=best_effort,
        coverage_upper_bound=coverage_bound,
        wall_time_s=time.perf_counter() - started,
    )
