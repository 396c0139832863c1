"""The fleet search: Algorithm 1 of the paper, with proofs kept honest.

R = 1, 2, ... TFS: the first R whose RP(T, R, kappa) is feasible is the answer. A fleet size is
ruled out either by a counting bound (:mod:`app.planner.compile.bounds`) or by the solver's proof of
infeasibility. A trial stopped by its time limit without a solution is "unknown": the search goes
on to R + 1 (feasibility is monotone in R), but the answer is then not proven minimal.

Stopping: ``should_stop`` (cancel, shutdown) raises ``PlanningCanceled`` with the trials so far,
wherever it is seen. ``deadline`` (a ``time.monotonic()`` instant) bounds the whole search,
model builds and translations included: the trial in progress ends with what it has, and then
the plan found so far is returned with ``time_limit_reached`` or, with none, ``PlanningTimeLimit``
is raised. Everything else is bounded by work limits, so that without a deadline (or one far
enough) the same scenario gives the same plan on any machine.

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

from app.planner.compile.bounds import ExplorationBound, describe_infeasibility, exploration_bound
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.solution import Solution
from app.planner.exact.model_size import check_model_size
from app.planner.fleet.strategies import best_coverage, default_trial, paper_trial
from app.planner.output.assemble import assemble_plan
from app.planner.types.errors import PlanningCanceled, PlanningTimeLimit
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import Plan, Trial
from app.planner.types.profiles import EnergyProfile
from app.planner.types.scenario import Scenario
from app.planner.types.stopping import StopCallback, Stopper, StopRequested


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


@dataclass
class _Search:
    """One run of Algorithm 1: the instance, its limits, and the trials so far."""

    instance: Instance
    limits: PlannerLimits
    stop: Stopper
    on_progress: ProgressCallback | None
    bound: ExplorationBound
    trials: list[Trial] = field(default_factory=list)

    def report(self, trying: int | None) -> None:
        if self.on_progress is not None:
            self.on_progress(SearchProgress(trying, list(self.trials)))

    def fleet_sizes(self) -> Solution | None:
        """R = 1, 2, ...: the plan of the first feasible fleet size (None when there is none,
        or when the deadline passed first: then ``stop.reached``)."""
        instance, bound = self.instance, self.bound
        k, last = instance.required_cells, instance.instants - 1
        for robots in range(1, instance.fleet_available + 1):
            self.stop.check_cancel()
            if bound.max_explored(robots, last) < k:
                reason = describe_infeasibility(bound, instance, robots)
                self.trials.append(Trial(fleet_size=robots, outcome="infeasible_by_bound", reason=reason))
                self.report(None)
                continue
            if self.stop.deadline_passed():
                return None
            self.report(robots)
            if instance.scenario.solver.formulation == "paper":
                trial, solution = paper_trial(instance, robots, bound, self.stop)
            else:
                trial, solution = default_trial(instance, robots, bound, self.limits, self.stop)
            self.stop.check_cancel()
            self.trials.append(trial)
            self.report(None)
            if solution is not None or self.stop.reached:
                return solution
        return None


def plan_mission(
    scenario: Scenario,
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
    on_progress: ProgressCallback | None = None,
    should_stop: StopCallback | None = None,
    deadline: float | None = None,
) -> Plan:
    """Find the minimum fleet meeting ERR within TRT, and its plan (Algorithm 1).

    ``should_stop`` is polled throughout (also from HiGHS's thread, during a solve); True raises
    PlanningCanceled. ``deadline`` is a ``time.monotonic()`` instant for the whole search: past
    it, the plan found so far is returned with ``time_limit_reached``, or PlanningTimeLimit is
    raised when there is none. A fleet size the deadline cut short is "unknown" or "feasible",
    never "infeasible"."""
    started = time.perf_counter()
    limits = limits or PlannerLimits()
    stop = Stopper(should_stop, deadline)
    instance = build_instance(scenario, profiles=profiles, limits=limits)
    if scenario.solver.formulation == "paper":
        check_model_size(instance, limits)
    run = _Search(instance, limits, stop, on_progress, exploration_bound(instance))
    try:
        answer = run.fleet_sizes()
        if answer is None and stop.reached:
            raise PlanningTimeLimit(
                "the time budget of the search was reached before any plan was found", trials=run.trials
            )
        best_effort: Solution | None = None
        coverage_bound: int | None = None
        if answer is None:
            best_effort, coverage_bound = best_coverage(instance, run.bound, limits, stop)
            stop.check_cancel()
    except StopRequested:
        raise PlanningCanceled("planning was canceled", trials=list(run.trials)) from None
    return assemble_plan(
        instance,
        run.trials,
        answer,
        best_effort=best_effort,
        coverage_upper_bound=coverage_bound,
        wall_time_s=time.perf_counter() - started,
        time_limit_reached=stop.reached,
    )
