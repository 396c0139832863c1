"""The fleet search: Algorithm 1 of the paper, with proofs kept honest.

R = 1, 2, ... TFS: the first R whose RP(T, R, kappa) is feasible is the answer. A fleet size is
ruled out either by a counting bound (:mod:`app.planner.compile.bounds`) or by the solver's proof of
infeasibility. A trial stopped by its time limit without a solution is "unknown": the search goes
on to R + 1 (feasibility is monotone in R), but the answer is then not proven minimal.

Stopping: ``should_stop`` (cancel, shutdown) raises ``PlanningCanceled`` with the trials so far,
wherever it is seen. ``deadline`` (a ``time.monotonic()`` instant) bounds the whole search,
model builds and translations included (its work stops ``RETURN_RESERVE_S`` before it, so that the
plan is assembled and returned by then): the trial in progress ends with what it has, and then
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
from app.planner.compile.compositions import (
    check_compositions,
    composition_key,
    dominated_by,
    ordered_compositions,
)
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.replan import build_replan
from app.planner.compile.robots import Composition, Robot, sent_composition
from app.planner.compile.solution import Solution
from app.planner.exact.model_size import check_model_size
from app.planner.fleet.explain import explain_infeasibility
from app.planner.fleet.strategies import (
    BUDGET_REACHED,
    best_coverage,
    cannot_bind,
    coverage_teams,
    default_trial,
    exact_model_built,
    feasible_trial,
    paper_trial,
    who,
)
from app.planner.heuristics.greedy import construct, greedy_once
from app.planner.heuristics.improve import Improved, improve, plan_score
from app.planner.heuristics.routing import route, routing_applies
from app.planner.output.assemble import assemble_plan, every_composition_ruled_out
from app.planner.types.errors import PlanningCanceled, PlanningTimeLimit
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import BestSoFar, Infeasibility, Plan, ReplanSummary, Trial
from app.planner.types.profiles import EnergyProfile
from app.planner.types.replan import ReplanRequest
from app.planner.types.scenario import Scenario
from app.planner.types.stopping import StopCallback, Stopper, StopRequested, work_deadline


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
    """Every check that needs more than one field (raises InvalidScenarioError), the limits the
    search would refuse the scenario for included (its compositions, a paper model's size)."""
    limits = limits or PlannerLimits()
    instance = build_instance(scenario, profiles=profiles, limits=limits)
    check_compositions(instance, limits.max_compositions)
    if scenario.solver.formulation == "paper":
        check_model_size(instance, limits)


@dataclass
class _Search:
    """One run of Algorithm 1: the instance, its limits, and the trials so far.

    It tries compositions in the order of :mod:`app.planner.compile.compositions` (for a single-profile
    fleet: 1, 2, ... TFS robots) until one is feasible, then the rest of that composition's key
    (fewest robots and least cost, or the other way round), for the earliest completion."""

    instance: Instance
    limits: PlannerLimits
    stop: Stopper
    on_progress: ProgressCallback | None
    bound: ExplorationBound
    trials: list[Trial] = field(default_factory=list)
    incumbent: _Incumbent | None = None
    trying: int | None = None
    answer: _Answer | None = None
    undecided: bool = False
    """Some composition before the answer (in the search's order) is neither ruled out nor feasible."""
    short_of_target: tuple[tuple[Robot, ...], list[list[int]]] | None = None
    """The last greedy run of :meth:`quick_upper_bound` (its robots and paths), when none met K."""
    _infeasible: list[Composition] = field(default_factory=list)
    _bound_reasons: dict[Composition, str | None] = field(default_factory=dict)

    def report(self, trying: int | None) -> None:
        self.trying = trying
        if self.on_progress is not None:
            self.on_progress(SearchProgress(trying, list(self.trials), self._best()))

    def _best(self) -> BestSoFar | None:
        inc = self.incumbent
        if inc is None:
            return None
        mixed = len(self.instance.kinds) > 1
        return BestSoFar(
            fleet_size=sum(inc.counts),
            composition=list(inc.counts) if mixed else None,
            fleet_size_lower_bound=self.fleet_lower_bound(),
            completion_epochs=inc.solution.completion_epochs,
            completion_s=self.instance.time_s(inc.solution.completion_epochs),
            completion_lower_bound_epochs=inc.completion_lb,
        )

    @cached_property
    def order(self) -> list[Composition]:
        return ordered_compositions(self.instance)

    def robots_of(self, counts: Composition) -> tuple[Robot, ...]:
        return self.instance.robots(counts)

    def ruled_out_by_bound(self, counts: Composition) -> str | None:
        """Why the counting bounds (or the launch limits) rule ``counts`` out (None: they do
        not); computed once per composition (progress reports ask again and again)."""
        if counts not in self._bound_reasons:
            self._bound_reasons[counts] = self._bound_reason(counts)
        return self._bound_reasons[counts]

    def _bound_reason(self, counts: Composition) -> str | None:
        instance = self.instance
        capacity = instance.launch_capacity
        if capacity is not None and sum(counts) > capacity:
            return f"launch points: at most {capacity} robots may start at them, {sum(counts)} sent"
        team = self.robots_of(counts)
        if self.bound.max_explored(team, instance.instants - 1) < instance.required_cells:
            return describe_infeasibility(self.bound, instance, team)
        return None

    @cached_property
    def first_unbounded(self) -> Composition | None:
        """The first composition (in the search's order) the counting bounds do not rule out."""
        return next((c for c in self.order if self.ruled_out_by_bound(c) is None), None)

    def fleet_lower_bound(self) -> int:
        """The fewest robots of a composition not ruled out by the bounds and the trials so far."""
        decided = {self._trial_counts(t): t for t in self.trials}
        best: int | None = None
        for counts in self.order:
            trial = decided.get(counts)
            if trial is not None and trial.outcome in ("infeasible", "infeasible_by_bound"):
                continue
            if trial is None and self.ruled_out_by_bound(counts) is not None:
                continue
            size = sum(counts)
            best = size if best is None else min(best, size)
        return best if best is not None else self.instance.fleet_available + 1

    def offer(self, robots: tuple[Robot, ...], solution: Solution, completion_lb: int) -> None:
        """A plan found somewhere in the search: kept (and reported) if it is the best so far
        (first in the search's order, then earliest completion)."""
        counts = self._counts(robots)
        key = (composition_key(self.instance, counts), solution.completion_epochs)
        inc = self.incumbent
        if inc is None or key < (composition_key(self.instance, inc.counts), inc.solution.completion_epochs):
            self.incumbent = _Incumbent(counts, solution, completion_lb)
            self.report(self.trying)

    def _counts(self, robots: tuple[Robot, ...]) -> Composition:
        return sent_composition(len(self.instance.kinds), robots)

    def quick_upper_bound(self) -> None:
        """A greedy run at the first composition the bounds leave and then (one kind) at fleet
        sizes R0 + 1, R0 + 3, R0 + 7, ... or (a mix) at every robot of the fleet, until one meets
        the target: a plan to show while the search proves the minimum, and to answer with if
        the time budget ends the search first."""
        instance = self.instance
        first = self.first_unbounded
        if first is None:
            return
        tries: list[Composition]
        if len(instance.kinds) == 1:
            tries, step, robots = [], 1, first[0]
            while robots <= instance.fleet_available:
                tries.append((robots,))
                if robots == instance.fleet_available:
                    break
                robots = min(instance.fleet_available, first[0] + step)
                step *= 2
        else:
            teams = coverage_teams(instance, self.bound)
            everyone = self._counts(teams[0]) if teams else first
            tries = [first] if everyone == first else [first, everyone]
        work = 0
        for counts in tries:
            if work >= self.limits.construct_work:
                return
            self.stop.check_cancel()
            team = self.robots_of(counts)
            if not team:
                continue
            binds = not cannot_bind(instance, team)  # then cheaper moves first: energy is the limit
            rng = random.Random(instance.scenario.solver.seed)
            built = greedy_once(instance, team, rng, True, cheapest_first=binds, stop=self.stop)
            work += built.work
            if built.reached_target:
                lb = self._completion_lb(team)
                self.offer(team, Solution.from_paths(instance, built.paths, team), lb)
                return
            self.short_of_target = (team, built.paths)
            if self.stop.expired():
                return

    def descend(self) -> None:
        """Issue 20: before any exact trial, the quick upper bound's plan one robot fewer at a
        time, down to the first fleet size the bounds leave: its robot that explores least is
        dropped and the rest re-routed toward K (routed as a vehicle-routing problem where
        re-routing stalls; :meth:`_toward_target`). Each plan that reaches K is offered as the best
        so far, and the fleet search's trial of its size starts from it (:meth:`fleet_sizes`), so
        the exact trials below it only have proofs left to find: where they cannot finish within
        the budget (a small area whose MILP is tried, a deadline), the answer is the fewest
        robots the heuristics reached, not the constructive plan's size. One kind of robot,
        outside replans; work limits decide each step.

        It runs only where the trials would spend the budget on exact models: not on areas
        small enough for the exact state search (``PlannerLimits.exhaustive_max_cells``), which
        decides their trials sooner than re-routing runs (measured on the frontier's T1 block:
        3 x 3 cells proven in 0.01 s took 30 s with it), and not where the models are beyond
        ``PlannerLimits.max_exact_binaries``: there the trials are constructive plans, quick,
        and :meth:`improve_answer` goes one robot fewer from the trial's plan, the best of many
        greedy runs, so the descent would only take time the search lacks later (in a first
        frontier run with it there, on a machine shared with another job, t3-6 got 17 robots
        and t3-4 18, one more each than without it)."""
        instance, limits = self.instance, self.limits
        if limits.improve_work <= 0 or len(instance.kinds) > 1 or instance.replanning:
            return
        first = self.first_unbounded
        if first is None or instance.grid.free_count <= limits.exhaustive_max_cells:
            return
        if not exact_model_built(instance, self.robots_of(first), limits):
            return
        if self.incumbent is None and self.short_of_target is not None:
            self._rescue(*self.short_of_target)
        while self.incumbent is not None and not self.stop.expired():
            self.stop.check_cancel()
            below = self.incumbent.counts[0] - 1
            if below < 1 or self.ruled_out_by_bound((below,)) is not None:
                return
            if not self._offer_toward_target(*_without_least_explorer(self.incumbent.solution)):
                return

    def _rescue(self, team: tuple[Robot, ...], paths: list[list[int]]) -> None:
        """No greedy run met K, even at the largest fleet: that run re-routed toward K, with no
        more than ``improve_work / RESCUE_SHARE`` units and no routing step, and offered if it
        gets there; then the exact trials, which may not finish within the budget, do not leave
        a user who has exactly the fleet needed without a plan. Kept small, since it holds the
        first trial back (a full re-routing and routing step held it back 11 s on the test
        suite's serpentine maze, whose trials decide in seconds)."""
        lb = self._completion_lb(team)
        work = self.limits.improve_work // RESCUE_SHARE
        improved = self._improve(team, paths, lb, stall_work=work // 4, until_target=True, max_work=work)
        self._offer_at_target(team, improved.solution, lb)

    def _offer_toward_target(self, team: tuple[Robot, ...], paths: list[list[int]]) -> bool:
        """``paths`` (a plan of ``team``) taken toward K by :meth:`_toward_target`, no further;
        offered, and True, when it gets there."""
        lb = self._completion_lb(team)
        solution, _ = self._toward_target(team, paths, lb, ROUTING_SHARE_FOR_FEWER, until_target=True)
        return self._offer_at_target(team, solution, lb)

    def _completion_lb(self, team: tuple[Robot, ...]) -> int:
        """The counting lower bound on ``team``'s completion (0 when K is out of its reach)."""
        return self.bound.completion_lower_bound(team, self.instance.required_cells) or 0

    def _offer_at_target(self, team: tuple[Robot, ...], solution: Solution, lb: int) -> bool:
        """``solution`` offered, and True, when it explores K cells."""
        if solution.replay.explored_by_instant[-1] < self.instance.required_cells:
            return False
        self.offer(team, solution, lb)
        return True

    def time_limit_answer(self) -> Solution | None:
        """The deadline ended the search with no answer: the best plan found so far, as a trial
        whose composition is not proven first (those before it are left undecided)."""
        inc = self.incumbent
        if inc is None:
            return None
        key = composition_key(self.instance, inc.counts)
        self.trials = [t for t in self.trials if composition_key(self.instance, self._trial_counts(t)) < key]
        how = "the best plan found before the time budget ran out"
        trial = feasible_trial(
            self.instance,
            self.robots_of(inc.counts),
            inc.solution,
            inc.completion_lb,
            0.0,
            None,
            how,
            BUDGET_REACHED,
        )
        self.trials.append(trial)
        self.answer = _Answer(inc.counts, inc.solution, trial)
        self.undecided = True
        return inc.solution

    def _trial_counts(self, trial: Trial) -> Composition:
        return tuple(trial.composition) if trial.composition is not None else (trial.fleet_size,)

    def fleet_sizes(self) -> Solution | None:
        """Compositions in order: the plan of the first feasible one (and, among those with its
        key, the earliest completion); None when there is none, or when the deadline passed
        first (then ``stop.reached``)."""
        instance = self.instance
        for counts in self.order:
            if self.answer is not None and composition_key(instance, counts) != composition_key(
                instance, self.answer.counts
            ):
                break
            self.stop.check_cancel()
            team = self.robots_of(counts)
            reason = self.ruled_out_by_bound(counts) or self._dominated(counts)
            if reason is not None:
                self.trials.append(Trial(**who(instance, team), outcome="infeasible_by_bound", reason=reason))
                self.report(None)
                continue
            if self.stop.deadline_passed():
                return None
            self.report(sum(counts))
            if instance.scenario.solver.formulation == "paper":
                trial, solution = paper_trial(instance, team, self.bound, self.stop)
            else:
                known = self.incumbent
                trial, solution = default_trial(
                    instance,
                    team,
                    self.bound,
                    self.limits,
                    self.stop,
                    self.offer,
                    known=known.solution if known is not None and known.counts == counts else None,
                )
            self.stop.check_cancel()
            self.trials.append(trial)
            if solution is not None:
                self.offer(team, solution, trial.completion_lower_bound_epochs or 0)
                better = (
                    self.answer is None or solution.completion_epochs < self.answer.solution.completion_epochs
                )
                if better:
                    self.answer = _Answer(counts, solution, trial)
            elif trial.outcome == "infeasible":
                self._infeasible.append(counts)
            elif self.answer is None:
                self.undecided = True
            self.report(None)
            if self.stop.reached:
                break
        return self.answer.solution if self.answer is not None else None

    def improve_unanswered(self) -> None:
        """No fleet size met the target, but the largest one tried ended with neither a plan nor
        a proof (its constructive plan misses K): re-route that plan toward K
        (:mod:`app.planner.heuristics.improve`), so that a user with exactly the minimum fleet
        is not told "no plan" while the work limit allows more. A plan found is the answer."""
        instance = self.instance
        if self.answer is not None or self.limits.improve_work <= 0:
            return
        if len(instance.kinds) > 1 or instance.replanning:
            return
        unknown = [i for i, t in enumerate(self.trials) if t.outcome == "unknown"]
        if not unknown or self.stop.expired():
            return
        index = max(unknown, key=lambda i: self.trials[i].fleet_size)
        counts = self._trial_counts(self.trials[index])
        team = self.robots_of(counts)
        lb = self._completion_lb(team)
        clock = time.perf_counter()
        built = construct(
            instance,
            team,
            seed=instance.scenario.solver.seed,
            max_restarts=self.limits.construct_restarts,
            max_work=self.limits.construct_work,
            target_completion=lb,
            stop=self.stop,
        )
        solution, how = self._toward_target(team, built.paths, lb, ROUTING_SHARE_FOR_UNANSWERED)
        if solution.replay.explored_by_instant[-1] < instance.required_cells:
            return
        trial = feasible_trial(
            instance, team, solution, lb, time.perf_counter() - clock, None, f"its constructive plan {how}"
        )
        self._adopt(index, counts, solution, trial)

    def improve_answer(self) -> None:
        """After Algorithm 1, spend ``PlannerLimits.improve_work`` on the answer (issue 20): first
        fewer robots, then an earlier completion, each by re-routing robots
        (:mod:`app.planner.heuristics.improve`); a plan found replaces the answer only when its
        replay holds. Work limits decide, so the same input gives the same plan anywhere."""
        if self.answer is None or self.limits.improve_work <= 0:
            return
        if len(self.instance.kinds) == 1 and not self.instance.replanning:
            while self._one_robot_fewer():
                pass
        self._earlier_completion()

    def _one_robot_fewer(self) -> bool:
        """The answer's plan less its robot that explores least, re-routed until it reaches K:
        then it is the answer at one robot fewer (whose trial had ended with neither a plan nor a
        proof). False when that size is ruled out, was not tried, or stays short of K."""
        answer = self.answer
        assert answer is not None
        below = (answer.counts[0] - 1,)
        index = next((i for i, t in enumerate(self.trials) if self._trial_counts(t) == below), None)
        if index is None or self.trials[index].outcome != "unknown" or self.stop.expired():
            return False
        team, paths = _without_least_explorer(answer.solution)
        lb = self._completion_lb(team)
        clock = time.perf_counter()
        solution, how = self._toward_target(team, paths, lb, ROUTING_SHARE_FOR_FEWER)
        if solution.replay.explored_by_instant[-1] < self.instance.required_cells:
            return False
        how = f"the plan of {answer.counts[0]} robots less the one exploring least, {how}"
        trial = feasible_trial(self.instance, team, solution, lb, time.perf_counter() - clock, None, how)
        self._adopt(index, below, solution, trial)
        return True

    def _toward_target(
        self,
        team: tuple[Robot, ...],
        paths: list[list[int]],
        lb: int,
        time_share: float = 1.0,
        until_target: bool = False,
    ) -> tuple[Solution, str]:
        """``paths`` (a plan of ``team`` short of K) re-routed toward K (``until_target``: no
        further once a plan reaches it); if that stays short, routed as a vehicle-routing
        problem (:mod:`app.planner.heuristics.routing`: a tight fleet, where every joule counts;
        at most ``time_share`` of the time left before a deadline) and re-routed again. The
        better plan, and how it was made."""
        instance, limits = self.instance, self.limits
        stall = limits.improve_work // STALL_SHARE
        improved = self._improve(team, paths, lb, stall_work=stall, until_target=until_target)
        best = improved.solution
        how = f"re-routed ({improved.improvements} improvements in {improved.moves} re-routings)"
        if (
            best.replay.explored_by_instant[-1] >= instance.required_cells
            or limits.routing_iterations <= 0
            or not routing_applies(instance, team, limits.routing_max_cells)
            or self.stop.expired()
        ):
            return best, how
        routed = route(
            instance,
            team,
            best.paths,
            iterations=limits.routing_iterations,
            seed=instance.scenario.solver.seed,
            stop=self.stop,
            time_share=time_share,
        )
        how += f", then routed by PyVRP ({routed.iterations} iterations"
        if routed.solution.replay.explored_by_instant[-1] >= instance.required_cells:
            return routed.solution, how + ")"
        again = self._improve(team, routed.solution.paths, lb, until_target=True)
        if plan_score(instance, again.solution)[:2] <= plan_score(instance, best)[:2]:
            return best, how + ")"  # (short of K either way: the caller keeps neither)
        how += f") and re-routed again ({again.improvements} improvements in {again.moves} re-routings)"
        return again.solution, how

    def _adopt(self, index: int, counts: Composition, plan: Solution, trial: Trial) -> None:
        """``trial`` (its plan ``plan``, of composition ``counts``) replaces trial ``index`` and
        is the answer: the search ends at the first feasible size, so the trials after it go."""
        self.trials = [*self.trials[:index], trial]
        self.answer = _Answer(counts, plan, trial)
        self.undecided = self._undecided_before(counts)
        self.offer(plan.robots, plan, trial.completion_lower_bound_epochs or 0)
        self.report(None)

    def _earlier_completion(self) -> None:
        """The answer's plan re-routed toward an earlier completion, down to its lower bound."""
        answer = self.answer
        assert answer is not None
        lb = answer.trial.completion_lower_bound_epochs or 0
        if answer.solution.completion_epochs <= lb or self.stop.expired():
            return
        clock = time.perf_counter()
        team = answer.solution.robots

        def progress(better: Solution) -> None:
            # Reported as the best so far, so that the gap to the lower bound shows as it narrows.
            self.offer(team, better, lb)

        improved = self._improve(team, answer.solution.paths, lb, progress)
        if improved.solution.completion_epochs >= answer.solution.completion_epochs:
            return
        how = (
            f"the trial's plan of {answer.solution.completion_epochs} epochs re-routed "
            f"({improved.improvements} improvements in {improved.moves} re-routings)"
        )
        elapsed = (answer.trial.solve_time_s or 0.0) + time.perf_counter() - clock
        trial = feasible_trial(self.instance, team, improved.solution, lb, elapsed, answer.trial.solver, how)
        self.trials = [trial if t is answer.trial else t for t in self.trials]
        self.answer = _Answer(answer.counts, improved.solution, trial)
        self.offer(team, improved.solution, lb)
        self.report(None)

    def _improve(
        self,
        team: tuple[Robot, ...],
        paths: list[list[int]],
        lb: int,
        on_better: Callable[[Solution], None] | None = None,
        stall_work: int | None = None,
        until_target: bool = False,
        max_work: int | None = None,
    ) -> Improved:
        return improve(
            self.instance,
            team,
            paths,
            seed=self.instance.scenario.solver.seed,
            max_work=self.limits.improve_work if max_work is None else max_work,
            completion_lower_bound=lb,
            stop=self.stop,
            on_better=on_better,
            stall_work=stall_work,
            until_target=until_target,
        )

    def _undecided_before(self, counts: Composition) -> bool:
        """Some composition before ``counts`` (in the search's order) is neither ruled out nor
        proven infeasible."""
        decided = {
            self._trial_counts(t) for t in self.trials if t.outcome in ("infeasible", "infeasible_by_bound")
        }
        key = composition_key(self.instance, counts)
        return any(
            c not in decided and self.ruled_out_by_bound(c) is None
            for c in self.order
            if composition_key(self.instance, c) < key
        )

    def _dominated(self, counts: Composition) -> str | None:
        """A reason when a composition proven infeasible has at least as many of every kind
        (feasibility is monotone: see :mod:`app.planner.compile.compositions`)."""
        other = dominated_by(counts, self._infeasible)
        if other is None or other == counts:
            return None
        return f"composition {list(other)} was proven infeasible, and this one has no more robots of any kind"


def _without_least_explorer(plan: Solution) -> tuple[tuple[Robot, ...], list[list[int]]]:
    """The plan's robots and paths less the robot that explores fewest cells first (on a tie,
    the lowest-numbered)."""
    drop = min(range(len(plan.paths)), key=lambda r: (plan.replay.first_explorations[r], r))
    team = tuple(robot for r, robot in enumerate(plan.robots) if r != drop)
    return team, [path for r, path in enumerate(plan.paths) if r != drop]


ROUTING_SHARE_FOR_FEWER = 0.5
"""Before a deadline, the routing step of a try at one robot fewer stops after this share of the
time left: the answer in hand then keeps the rest for an earlier completion. (Measured on the
frontier's T4 block: a try at 19 quadrupeds that the deadline cut took all of it, and the answer
of 20 completed in 95 epochs instead of 85.)"""
ROUTING_SHARE_FOR_UNANSWERED = 0.75
"""Before a deadline, the routing step of a search with no answer stops after this share of the
time left, which keeps the rest for the re-routing after it: that is what reaches K (measured on
the frontier's tight 19-quadruped case: from the 1,559-1,563 cells routing reached, 8-11 s of
re-routing to the 1,571 needed; from 1,565 with 1 s left, short of it)."""
STALL_SHARE = 16
"""Before the routing step, re-routing stops after improve_work / STALL_SHARE work units without
a better plan: where it stalls short of K, routing is the stronger method, and the budget is
better spent there. (Measured on the frontier's tight 19-quadruped case: at 4, re-routing ran
20 s from 1,517 to 1,537 cells and the deadline ended routing short of K; at 16, 4.5 s to 1,521,
and routing then re-routing reached K at 55 s of the 60 s budget.)"""
RESCUE_SHARE = 64
"""The re-routing of a greedy run short of K before the first trial (:meth:`_Search._rescue`)
spends at most improve_work / RESCUE_SHARE work units, and stops after a quarter of them without
a better plan."""


@dataclass(frozen=True)
class _Incumbent:
    counts: Composition
    solution: Solution
    completion_lb: int


@dataclass(frozen=True)
class _Answer:
    counts: Composition
    solution: Solution
    trial: Trial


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
    PlanningCanceled. ``deadline`` is a ``time.monotonic()`` instant for the whole search: its
    work stops a little before it (:func:`app.planner.types.stopping.work_deadline`), and the
    plan found so far is returned by then with ``time_limit_reached``, or PlanningTimeLimit is
    raised when there is none. A fleet size the deadline cut short is "unknown" or "feasible",
    never "infeasible"."""
    started = time.perf_counter()
    limits = limits or PlannerLimits()
    instance = build_instance(scenario, profiles=profiles, limits=limits)
    return _plan(instance, limits, Stopper(should_stop, work_deadline(deadline)), on_progress, started)


def validate_replan(
    scenario: Scenario,
    parent: Plan,
    request: ReplanRequest,
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
) -> None:
    """Every check of a replan against its parent plan (raises InvalidScenarioError naming the
    request's field), without planning."""
    build_replan(scenario, parent, request, profiles=profiles, limits=limits or PlannerLimits())


def replan_mission(
    scenario: Scenario,
    parent: Plan,
    request: ReplanRequest,
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
    on_progress: ProgressCallback | None = None,
    should_stop: StopCallback | None = None,
    deadline: float | None = None,
) -> Plan:
    """Plan the rest of ``parent``'s horizon from the state the field reports
    (:mod:`app.planner.compile.replan`): the fewest robots added (in the fleet's objective
    order), then the earliest completion; the robots in the field continue."""
    started = time.perf_counter()
    limits = limits or PlannerLimits()
    replan = build_replan(scenario, parent, request, profiles=profiles, limits=limits)
    plan = _plan(replan.instance, limits, Stopper(should_stop, work_deadline(deadline)), on_progress, started)
    added = [r.robot_id for r in plan.robots if r.robot_id not in replan.continuing]
    deployed = dict(replan.deployed)
    for robot in plan.robots:
        if robot.robot_id in added and robot.profile is not None:
            deployed[robot.profile] = deployed.get(robot.profile, 0) + 1
    summary = ReplanSummary(
        deployed=deployed,
        elapsed_s=replan.elapsed_s,
        continuing=list(replan.continuing),
        added=added,
        lost=list(replan.lost),
        cannot_last=list(replan.cannot_last),
        explored_before=replan.explored_before,
        reinforcements=request.reinforcements,
    )
    message = plan.message
    if replan.cannot_last:
        ids = ", ".join(str(i) for i in replan.cannot_last)
        message += f" Robot(s) {ids} cannot last the remaining horizon on their battery: planned as lost."
    return plan.model_copy(update={"replan": summary, "message": message})


def _plan(
    instance: Instance,
    limits: PlannerLimits,
    stop: Stopper,
    on_progress: ProgressCallback | None,
    started: float,
) -> Plan:
    if instance.scenario.solver.formulation == "paper":
        check_model_size(instance, limits)
    check_compositions(instance, limits.max_compositions)
    run = _Search(instance, limits, stop, on_progress, exploration_bound(instance))
    try:
        if instance.scenario.solver.formulation != "paper":
            run.quick_upper_bound()
            run.descend()
        answer = run.fleet_sizes()
        # Whether the deadline ended the fleet search (not the improvement after it).
        cut_short = stop.reached
        if instance.scenario.solver.formulation != "paper" and not cut_short:
            if answer is None:
                run.improve_unanswered()
            if run.answer is not None:
                run.improve_answer()
                answer = run.answer.solution
        if answer is None and cut_short:
            answer = run.time_limit_answer()
        if answer is None and cut_short:
            raise PlanningTimeLimit(
                "the time budget of the search was reached before any plan was found", trials=run.trials
            )
        best_effort: Solution | None = None
        coverage_bound: int | None = None
        infeasibility: Infeasibility | None = None
        if answer is None:
            best_effort, coverage_bound = best_coverage(instance, run.bound, limits, stop)
            stop.check_cancel()
            if not instance.replanning and every_composition_ruled_out(instance, run.trials):
                infeasibility = explain_infeasibility(
                    instance, run.bound, limits, stop, best_effort, coverage_bound
                )
                stop.check_cancel()
    except StopRequested:
        raise PlanningCanceled("planning was canceled", trials=list(run.trials)) from None
    return assemble_plan(
        instance,
        run.trials,
        run.answer.trial if run.answer is not None else None,
        answer,
        minimal=run.answer is not None and not run.undecided,
        fleet_lower_bound=run.fleet_lower_bound(),
        best_effort=best_effort,
        coverage_upper_bound=coverage_bound,
        wall_time_s=time.perf_counter() - started,
        time_limit_reached=stop.reached,
        infeasibility=infeasibility,
    )
