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

import random
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

from app.planner.compile.bounds import ExplorationBound, describe_infeasibility, exploration_bound
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.solution import Solution
from app.planner.exact.flow_model import energy_cannot_bind
from app.planner.exact.model_size import check_model_size
from app.planner.fleet.strategies import (
    BUDGET_REACHED,
    best_coverage,
    default_trial,
    feasible_trial,
    paper_trial,
)
from app.planner.heuristics.greedy import greedy_once
from app.planner.output.assemble import assemble_plan
from app.planner.types.errors import PlanningCanceled, PlanningTimeLimit
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import BestSoFar, Plan, Trial
from app.planner.types.profiles import EnergyProfile
from app.planner.types.scenario import Scenario
from app.planner.types.stopping import StopCallback, Stopper, StopRequested


@dataclass(frozen=True)
class SearchProgress:
    """Reported before each trial, after each one, and whenever a better plan is found."""

    trying_fleet_size: int | None
    trials: list[Trial] = field(default_factory=list)
    best: BestSoFar | None = None
    """The best plan found so far (fewest robots, then earliest completion), if any."""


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
    incumbent: _Incumbent | None = None
    trying: int | None = None

    def report(self, trying: int | None) -> None:
        self.trying = trying
        if self.on_progress is not None:
            self.on_progress(SearchProgress(trying, list(self.trials), self._best()))

    def _best(self) -> BestSoFar | None:
        inc = self.incumbent
        if inc is None:
            return None
        return BestSoFar(
            fleet_size=inc.robots,
            fleet_size_lower_bound=self.fleet_lower_bound(),
            completion_epochs=inc.solution.completion_epochs,
            completion_s=self.instance.time_s(inc.solution.completion_epochs),
            completion_lower_bound_epochs=inc.completion_lb,
        )

    @cached_property
    def first_unbounded(self) -> int | None:
        """The smallest fleet size the counting bounds do not rule out (None: they rule out all)."""
        instance, bound = self.instance, self.bound
        k, last = instance.required_cells, instance.instants - 1
        return next(
            (r for r in range(1, instance.fleet_available + 1) if bound.max_explored(r, last) >= k), None
        )

    def fleet_lower_bound(self) -> int:
        """The smallest fleet size not ruled out by the bounds and the trials so far."""
        ruled_out = 0
        for trial in self.trials:
            if trial.outcome not in ("infeasible", "infeasible_by_bound"):
                break
            ruled_out += 1
        return max(ruled_out + 1, self.first_unbounded or 1)

    def offer(self, robots: int, solution: Solution, completion_lb: int) -> None:
        """A plan found somewhere in the search: kept (and reported) if it is the best so far."""
        inc = self.incumbent
        if inc is None or (robots, solution.completion_epochs) < (inc.robots, inc.solution.completion_epochs):
            self.incumbent = _Incumbent(robots, solution, completion_lb)
            self.report(self.trying)

    def quick_upper_bound(self) -> None:
        """One greedy run at fleet sizes R0, R0 + 1, R0 + 3, R0 + 7, ... (R0 the first size the
        bounds leave), until one meets the target: a plan to show while the search proves the
        minimum, and to answer with if the time budget ends the search first."""
        instance, bound = self.instance, self.bound
        k = instance.required_cells
        first = self.first_unbounded
        if first is None:
            return
        binds = not energy_cannot_bind(instance)  # then cheaper moves first: energy is the limit
        step, robots, work = 1, first, 0
        while robots <= instance.fleet_available and work < self.limits.construct_work:
            self.stop.check_cancel()
            rng = random.Random(instance.scenario.solver.seed)
            built = greedy_once(instance, robots, rng, True, cheapest_first=binds, stop=self.stop)
            work += built.work
            if built.reached_target:
                lb = bound.completion_lower_bound(robots, k) or 0
                self.offer(robots, Solution.from_paths(instance, built.paths), lb)
                return
            if self.stop.expired() or robots == instance.fleet_available:
                return
            robots = min(instance.fleet_available, first + step)
            step *= 2

    def time_limit_answer(self) -> Solution | None:
        """The deadline ended the search with no answer: the best plan found so far, as a trial
        whose fleet size is not proven minimal (the sizes below it are left undecided)."""
        inc = self.incumbent
        if inc is None:
            return None
        self.trials = [t for t in self.trials if t.fleet_size < inc.robots]
        how = "the best plan found before the time budget ran out"
        self.trials.append(
            feasible_trial(
                self.instance, inc.robots, inc.solution, inc.completion_lb, 0.0, None, how, BUDGET_REACHED
            )
        )
        return inc.solution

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
                trial, solution = default_trial(instance, robots, bound, self.limits, self.stop, self.offer)
            self.stop.check_cancel()
            self.trials.append(trial)
            if solution is not None:
                self.offer(robots, solution, trial.completion_lower_bound_epochs or 0)
            self.report(None)
            if solution is not None or self.stop.reached:
                return solution
        return None


@dataclass(frozen=True)
class _Incumbent:
    robots: int
    solution: Solution
    completion_lb: int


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
        if scenario.solver.formulation != "paper":
            run.quick_upper_bound()
        answer = run.fleet_sizes()
        if answer is None and stop.reached:
            answer = run.time_limit_answer()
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
