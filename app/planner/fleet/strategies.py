"""Deciding one fleet size R: is RP(T, R, kappa) feasible, and how fast can R robots finish?

"paper" formulation: the per-robot RP MILP of :mod:`app.planner.exact.robot_model`, as the paper states it
(with the valid strengthenings of that module).

"default" formulation, cheapest proof first:
1. the constructive plan (:mod:`app.planner.heuristics.greedy`); meeting the counting lower bound on
   completion proves it optimal;
2. the exact state search (:mod:`app.planner.exact.state_search`) on instances small enough for it;
2a. where the per-robot model is built and a gap is left, the plan's robots re-planned one at a
   time by RP with the others fixed (:mod:`app.planner.exact.region`); reaching the counting
   bound proves the plan optimal;
3. the aggregated arc-flow relaxation (:mod:`app.planner.exact.flow_model`), started from the
   constructive plan: "infeasible" and its optimum are valid for RP, and when batteries cannot
   bind (or its decomposed paths pass the energy replay) its plan is optimal for RP;
4. only when energy binds and a gap is left, the per-robot RP MILP from the best plan so far.
Models larger than ``PlannerLimits.max_exact_binaries`` (integer variables) or
``max_model_terms`` (constraint terms, counted before the build) are not built; the gap is
reported.

Every stage is bounded by work limits (greedy work units, state-search states, HiGHS nodes when
``solver.max_nodes`` is set) and by the trial's ``solver.time_limit_s``. When the search's
deadline passes, the trial ends with what it has: its best plan ("feasible" unless proven), or
"unknown" without one, never "infeasible".
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from app.planner.compile.bounds import ExplorationBound
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot, composition_cost, sent_composition
from app.planner.compile.solution import Solution
from app.planner.exact.flow_model import build_flow_model, decompose, energy_cannot_bind, set_flow_start
from app.planner.exact.model_size import flow_model_too_large, robot_model_size_limit, robot_model_too_large
from app.planner.exact.region import resolve_robots
from app.planner.exact.robot_model import Objective, build_model, robot_paths, set_start_values
from app.planner.exact.solver import SolveOptions, SolveOutcome, solve
from app.planner.exact.state_search import ExactAnswer, search
from app.planner.heuristics.greedy import Constructed, construct
from app.planner.types.errors import SolverFailure
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import SolverStats, Trial
from app.planner.types.stopping import DeadlineReached, Stopper

BUDGET_REACHED = "the search's time budget was reached"


@dataclass
class _Clock:
    started: float

    @classmethod
    def start(cls) -> _Clock:
        return cls(time.perf_counter())

    def elapsed(self) -> float:
        return time.perf_counter() - self.started


def _options(instance: Instance, remaining_s: float | None = None) -> SolveOptions:
    opts = instance.scenario.solver
    limit = opts.time_limit_s if remaining_s is None else max(0.1, min(opts.time_limit_s, remaining_s))
    return SolveOptions(limit, opts.mip_rel_gap, opts.threads, opts.max_nodes)


def model_order(solution: Solution, team: tuple[Robot, ...]) -> list[list[int]]:
    """The plan's paths in the order of the model's robots ``team``: each path to a robot
    identical to its own (kind, starts, first battery), identical robots by cells explored
    first (non-increasing), the RP model's symmetry order."""
    spare = sorted(range(len(solution.paths)), key=lambda r: -solution.replay.first_explorations[r])
    paths: list[list[int]] = []
    for robot in team:
        r = next(i for i in spare if solution.robots[i] == robot)
        spare.remove(r)
        paths.append(solution.paths[r])
    return paths


def _uniform(team: tuple[Robot, ...]) -> bool:
    """All robots identical (one kind, one set of starts, one first battery)."""
    return all(robot == team[0] for robot in team)


def flow_model_applies(instance: Instance, team: tuple[Robot, ...]) -> bool:
    """The aggregated flow model plans identical robots sent from the one launch point (its
    robots are unnamed), with nothing explored before t_1 and nobody in the field."""
    return (
        bool(team)
        and _uniform(team)
        and team[0].robot_id is None
        and len(instance.launch) == 1
        and not instance.explored_at_start
    )


def exact_model_limit(instance: Instance, team: tuple[Robot, ...], limits: PlannerLimits) -> str | None:
    """Why a default trial of ``team`` builds no whole-team exact model (None: it builds one):
    the flow relaxation for identical robots from one launch point, else the per-robot model,
    each within ``max_exact_binaries`` and ``max_model_terms``."""
    if flow_model_applies(instance, team):
        return flow_model_too_large(instance, limits)
    return robot_model_size_limit(instance, len(team), limits)


def exact_model_built(instance: Instance, team: tuple[Robot, ...], limits: PlannerLimits) -> bool:
    """A default trial of ``team`` may build a whole-team exact model (:func:`exact_model_limit`)."""
    return exact_model_limit(instance, team, limits) is None


def cannot_bind(instance: Instance, team: tuple[Robot, ...]) -> bool:
    """No robot's battery can bind within the horizon (see ``energy_cannot_bind``)."""
    return all(energy_cannot_bind(instance, instance.kinds[r.kind].energy, r.battery_j) for r in team)


def who(instance: Instance, team: tuple[Robot, ...]) -> dict[str, Any]:
    """The Trial fields that name the robots: fleet size, and for a mixed fleet the composition
    and its cost."""
    if len(instance.kinds) == 1 and not instance.replanning:
        return {"fleet_size": len(team)}
    counts = sent_composition(len(instance.kinds), team)
    cost = composition_cost(instance.kinds, counts)
    return {"fleet_size": len(team), "composition": list(counts), "cost": float(cost)}


def solve_robot_model(
    instance: Instance,
    team: tuple[Robot, ...],
    bound: ExplorationBound,
    objective: Objective,
    start: Solution | None,
    stop: Stopper,
    remaining_s: float | None = None,
) -> tuple[SolveOutcome, Solution | None]:
    """The per-robot RP MILP (optionally from a MIP start); its best plan, replayed.

    Raises DeadlineReached when the deadline passes before HiGHS starts."""
    clock = _Clock.start()
    model = build_model(instance, team, bound, objective, stop)
    if start is not None:
        set_start_values(model, instance, model_order(start, team), team)
    outcome = solve(
        model, _options(instance, remaining_s), clock.elapsed(), warm_start=start is not None, stop=stop
    )
    if not outcome.has_solution:
        return outcome, None
    paths = robot_paths(model, len(team), instance.instants)
    if any(c < 0 for path in paths for c in path):
        raise SolverFailure("the solver's solution leaves a robot without a position")
    return outcome, Solution.from_paths(instance, paths, team)


def solve_flow_model(
    instance: Instance,
    team: tuple[Robot, ...],
    bound: ExplorationBound,
    objective: Objective,
    start: Solution | None,
    stop: Stopper,
) -> tuple[SolveOutcome, Solution | None]:
    """The aggregated flow relaxation; its plan if its decomposition passes the energy replay.

    Raises DeadlineReached when the deadline passes before HiGHS starts."""
    clock = _Clock.start()
    model = build_flow_model(instance, team, bound, objective, stop)
    if start is not None:
        set_flow_start(model, instance, start.paths)
    outcome = solve(model, _options(instance), clock.elapsed(), warm_start=start is not None, stop=stop)
    if not outcome.has_solution:
        return outcome, None
    relaxed = Solution.replayed(instance, decompose(model, instance, len(team), team[0].starts[0]), team)
    # The relaxation pools the batteries: where one of its robots runs dry it is not a plan.
    return outcome, relaxed if relaxed.battery_ok else None


def _ceil_bound(value: float | None, floor: int) -> int:
    return floor if value is None else max(floor, math.ceil(value - 1e-6))


def _fractions(instance: Instance, solution: Solution) -> list[float]:
    free = instance.grid.free_count
    return [round(n / free, 6) for n in solution.replay.explored_by_instant]


def stop_phrase(instance: Instance, outcome: SolveOutcome) -> str | None:
    """Which limit stopped a solve before its proof, in words (None when nothing did)."""
    if outcome.stopped_by == "deadline":
        return BUDGET_REACHED
    if outcome.stopped_by == "node_limit":
        return f"node limit of {instance.scenario.solver.max_nodes} reached"
    if outcome.stopped_by == "iteration_limit":
        return "HiGHS's iteration limit reached"
    if outcome.stopped_by == "solution_limit":
        return "HiGHS's solution limit reached"
    if outcome.stopped_by == "time_limit":
        return f"time limit {instance.scenario.solver.time_limit_s:g} s reached"
    return None


def feasible_trial(
    instance: Instance,
    team: tuple[Robot, ...],
    solution: Solution,
    lower_bound: int,
    elapsed_s: float,
    stats: SolverStats | None,
    how: str,
    stopped: str | None = None,
) -> Trial:
    """A trial with a plan; ``stopped`` names the limit that ended the work short of a proof."""
    proven = solution.completion_epochs <= lower_bound
    if proven:
        reason = f"optimal: completion {solution.completion_epochs} epochs ({how})"
    else:
        reason = (
            f"plan of {solution.completion_epochs} epochs ({how}); completion lower bound "
            f"{lower_bound} epochs, not proven optimal"
        )
        if stopped is not None:
            reason += f" ({stopped})"
    return Trial(
        **who(instance, team),
        outcome="optimal" if proven else "feasible",
        reason=reason,
        completion_epochs=solution.completion_epochs,
        completion_s=instance.time_s(solution.completion_epochs),
        completion_lower_bound_epochs=solution.completion_epochs if proven else lower_bound,
        explored_fraction_by_instant=_fractions(instance, solution),
        solve_time_s=round(elapsed_s, 4),
        solver=stats,
    )


def _no_plan_trial(
    instance: Instance,
    team: tuple[Robot, ...],
    outcome: SolveOutcome,
    lower_bound: int,
    elapsed_s: float,
    model: str,
) -> Trial:
    if outcome.status == "infeasible":
        return Trial(
            **who(instance, team),
            outcome="infeasible",
            reason=f"HiGHS proved the {model} infeasible with {len(team)} robot(s)",
            completion_lower_bound_epochs=lower_bound,
            solve_time_s=round(elapsed_s, 4),
            solver=outcome.stats,
        )
    why = stop_phrase(instance, outcome) or "stopped"
    return _unknown_trial(instance, team, why, lower_bound, elapsed_s, f" ({model})", outcome.stats)


def _unknown_trial(
    instance: Instance,
    team: tuple[Robot, ...],
    why: str,
    lower_bound: int,
    elapsed_s: float,
    where: str = "",
    stats: SolverStats | None = None,
) -> Trial:
    """A trial that ended with neither a plan nor a proof; ``why`` names the limit that stopped it."""
    return Trial(
        **who(instance, team),
        outcome="unknown",
        reason=f"{why} with neither a plan nor a proof of infeasibility{where}",
        completion_lower_bound_epochs=lower_bound,
        solve_time_s=round(elapsed_s, 4),
        solver=stats,
    )


def out_of_time_trial(
    instance: Instance,
    team: tuple[Robot, ...],
    best: Solution | None,
    lower_bound: int,
    elapsed_s: float,
    how: str,
) -> tuple[Trial, Solution | None]:
    """The deadline passed during this trial: its best plan so far, or "unknown"."""
    if best is not None:
        trial = feasible_trial(instance, team, best, lower_bound, elapsed_s, None, how, BUDGET_REACHED)
        return trial, best
    return _unknown_trial(instance, team, BUDGET_REACHED, lower_bound, elapsed_s), None


def _best(a: Solution | None, b: Solution | None) -> Solution | None:
    if a is None:
        return b
    if b is None:
        return a
    return b if b.completion_epochs < a.completion_epochs else a


def nobody_trial(instance: Instance) -> tuple[Trial, Solution | None]:
    """A replan that sends nobody and has nobody in the field: the cells explored so far are
    all there will be."""
    plan = Solution.from_paths(instance, [], ())
    if plan.replay.explored_by_instant[-1] >= instance.required_cells:
        how = "the cells explored so far meet the target"
        return feasible_trial(instance, (), plan, 0, 0.0, None, how), plan
    explored, k = len(instance.explored_at_start), instance.required_cells
    reason = f"no robot is left and {explored} cells are explored, {k} required"
    return Trial(**who(instance, ()), outcome="infeasible", reason=reason), None


def paper_trial(
    instance: Instance, team: tuple[Robot, ...], bound: ExplorationBound, stop: Stopper
) -> tuple[Trial, Solution | None]:
    if not team:
        return nobody_trial(instance)
    lb = bound.completion_lower_bound(team, instance.required_cells) or 0
    clock = _Clock.start()
    try:
        outcome, solution = solve_robot_model(instance, team, bound, "completion", None, stop)
    except DeadlineReached:
        return out_of_time_trial(instance, team, None, lb, clock.elapsed(), "RP MILP")
    if solution is None:
        return _no_plan_trial(instance, team, outcome, lb, clock.elapsed(), "RP model"), None
    best_lb = (
        solution.completion_epochs
        if outcome.status == "optimal"
        else _ceil_bound(outcome.stats.best_bound, lb)
    )
    trial = feasible_trial(
        instance,
        team,
        solution,
        best_lb,
        clock.elapsed(),
        outcome.stats,
        "RP MILP",
        stop_phrase(instance, outcome),
    )
    return trial, solution


def _construct(
    instance: Instance,
    team: tuple[Robot, ...],
    limits: PlannerLimits,
    stop: Stopper,
    target: int | None = None,
) -> Constructed:
    return construct(
        instance,
        team,
        seed=instance.scenario.solver.seed,
        max_restarts=limits.construct_restarts,
        max_work=limits.construct_work,
        target_completion=target,
        stop=stop,
    )


PlanFound = Callable[[tuple[Robot, ...], Solution, int], None]
"""Told of each plan a trial finds before it ends: (its robots, plan, completion lower bound)."""


def default_trial(
    instance: Instance,
    team: tuple[Robot, ...],
    bound: ExplorationBound,
    limits: PlannerLimits,
    stop: Stopper,
    on_plan: PlanFound | None = None,
    known: Solution | None = None,
) -> tuple[Trial, Solution | None]:
    """Constructive plan, then the exact stages. ``known``: a plan of this composition found
    before the trial (the search's descent), which the trial starts from when it completes
    earlier than the constructive plan or that plan misses K."""
    if not team:
        return nobody_trial(instance)
    lb = bound.completion_lower_bound(team, instance.required_cells) or 0
    clock = _Clock.start()
    built = _construct(instance, team, limits, stop, target=lb)
    best = Solution.from_paths(instance, built.paths, team) if built.reached_target else None
    if best is not None and on_plan is not None:
        on_plan(team, best, lb)
    source = "constructive plan"
    if known is not None and _best(best, known) is known:
        best, source = known, "re-routed plan found before the trial"
    if best is not None and best.completion_epochs <= lb:
        how = f"{source} meets the counting lower bound of {lb} epochs"
        return feasible_trial(instance, team, best, lb, clock.elapsed(), None, how), best
    stage = _Stage(best, lb, clock, built, source)
    try:
        stop.check()
        return _exact_stages(instance, team, bound, limits, stop, stage)
    except DeadlineReached:
        how = "best plan so far" if stage.best is not best else source
        return out_of_time_trial(instance, team, stage.best, stage.lb, clock.elapsed(), how)


@dataclass
class _Stage:
    """What a default trial has so far: its best plan, its completion lower bound."""

    best: Solution | None
    lb: int
    clock: _Clock
    built: Constructed
    source: str = "constructive plan"
    """Where ``best`` came from, in words."""


def _exact_stages(
    instance: Instance,
    team: tuple[Robot, ...],
    bound: ExplorationBound,
    limits: PlannerLimits,
    stop: Stopper,
    stage: _Stage,
) -> tuple[Trial, Solution | None]:
    """Steps 2-4 of a default trial, after a constructive plan that is not proven optimal."""
    known = stage.best.completion_epochs if stage.best is not None else None
    exact = _exhaustive(instance, team, "completion", limits, stop, known_completion=known)
    if exact is not None:
        return _exhaustive_trial(instance, team, exact, stage)
    stop.check()
    proven = _region_stage(instance, team, bound, limits, stop, stage)
    if proven is not None:
        return proven
    too_large = exact_model_limit(instance, team, limits)
    if too_large is not None:
        explored = stage.built.explored_by_instant[-1]
        return _beyond_limits(
            instance, team, stage.best, stage.lb, stage.clock.elapsed(), explored, too_large, stage.source
        )
    if not flow_model_applies(instance, team):
        # Robots of several kinds or starts: the per-robot model is the exact one.
        return _robot_stage(instance, team, bound, stop, stage, instance.scenario.solver.time_limit_s)
    outcome, relaxed = solve_flow_model(instance, team, bound, "completion", stage.best, stop)
    elapsed = stage.clock.elapsed()
    if outcome.status == "infeasible":
        return _no_plan_trial(instance, team, outcome, stage.lb, elapsed, "flow relaxation"), None
    if outcome.status == "optimal" and outcome.stats.objective is not None:
        stage.lb = max(stage.lb, round(outcome.stats.objective))
    else:
        stage.lb = _ceil_bound(outcome.stats.best_bound, stage.lb)
    best = stage.best = _best(stage.best, relaxed)
    if best is not None and best.completion_epochs <= stage.lb:
        how = "flow relaxation, exact here"
        return feasible_trial(instance, team, best, stage.lb, elapsed, outcome.stats, how), best
    if cannot_bind(instance, team) or robot_model_too_large(instance, len(team), limits):
        # Batteries cannot bind: the relaxation's bound is the best proof there is.
        if best is None:
            return _no_plan_trial(instance, team, outcome, stage.lb, elapsed, "flow relaxation"), None
        stopped = stop_phrase(instance, outcome)
        return feasible_trial(
            instance, team, best, stage.lb, elapsed, outcome.stats, "flow relaxation", stopped
        ), best
    remaining = instance.scenario.solver.time_limit_s - outcome.stats.wall_time_s
    return _robot_stage(instance, team, bound, stop, stage, remaining)


REGION_MAX_ROBOTS = 4
"""Robots of a trial's plan re-planned one at a time by RP with the others fixed
(:func:`_region_stage`), before the whole-team models: a count, so that work decides."""
REGION_MAX_NODES = 1_000
"""HiGHS nodes of each of those solves, which run without presolve (a work limit; measured on
the frontier's t2-12 and t2-18, each closed at the root in 2.6-3.4 s)."""


def _region_stage(
    instance: Instance,
    team: tuple[Robot, ...],
    bound: ExplorationBound,
    limits: PlannerLimits,
    stop: Stopper,
    stage: _Stage,
) -> tuple[Trial, Solution] | None:
    """Step 2a: the best plan's robots re-planned one at a time by the exact RP model with the
    others fixed (:mod:`app.planner.exact.region`), where that model is built. A plan that
    completes earlier becomes the trial's best; one that meets the counting bound is the
    trial's answer, proven optimal, and the whole-team models are not needed. (Measured on the
    frontier's t2-18, 3 quadrupeds: the flow relaxation spends the 30 s budget at 19 epochs
    against a bound of 18; the first robot re-planned gives 18, in a 2.6 s solve.)"""
    best = stage.best
    if best is None or best.completion_epochs <= stage.lb or len(team) < 2:
        return None
    if robot_model_too_large(instance, len(team), limits):
        return None
    remaining = instance.scenario.solver.time_limit_s - stage.clock.elapsed()
    options = dataclasses.replace(_options(instance, remaining), max_nodes=REGION_MAX_NODES, presolve=False)
    resolved = resolve_robots(instance, best, bound, stage.lb, options, stop, REGION_MAX_ROBOTS)
    if resolved.improvements == 0:
        return None
    stage.best = resolved.solution
    robots = "1 robot" if resolved.improvements == 1 else f"{resolved.improvements} robots"
    solves = "1 solve" if resolved.solves == 1 else f"{resolved.solves} solves"
    stage.source = f"{stage.source} with {robots} re-planned by the RP model, the others fixed ({solves})"
    if stage.best.completion_epochs > stage.lb:
        return None
    how = f"{stage.source}, meets the counting lower bound of {stage.lb} epochs"
    return feasible_trial(instance, team, stage.best, stage.lb, stage.clock.elapsed(), None, how), stage.best


def _robot_stage(
    instance: Instance,
    team: tuple[Robot, ...],
    bound: ExplorationBound,
    stop: Stopper,
    stage: _Stage,
    remaining_s: float,
) -> tuple[Trial, Solution | None]:
    """Step 4: the per-robot RP MILP from the best plan so far, within the trial's time left."""
    full, solution = solve_robot_model(instance, team, bound, "completion", stage.best, stop, remaining_s)
    final = _best(stage.best, solution)
    if final is None:
        return _no_plan_trial(instance, team, full, stage.lb, stage.clock.elapsed(), "RP model"), None
    if full.status == "optimal" and solution is not None:
        lb = max(stage.lb, solution.completion_epochs)
    else:
        lb = _ceil_bound(full.stats.best_bound, stage.lb)
    how = "RP MILP from the best plan"
    stopped = stop_phrase(instance, full)
    return feasible_trial(instance, team, final, lb, stage.clock.elapsed(), full.stats, how, stopped), final


def _exhaustive_trial(
    instance: Instance, team: tuple[Robot, ...], exact: ExactAnswer, stage: _Stage
) -> tuple[Trial, Solution | None]:
    if exact.paths is None and stage.best is not None:
        # Only plans completing before the constructive plan were searched for: there is none.
        best, elapsed = stage.best, stage.clock.elapsed()
        how = f"exhaustive search over joint states: none completes before {best.completion_epochs} epochs"
        return feasible_trial(instance, team, best, best.completion_epochs, elapsed, None, how), best
    if exact.paths is None:
        return Trial(
            **who(instance, team),
            outcome="infeasible",
            reason=(
                f"exhaustive search over joint states: at most {exact.max_explored} of "
                f"{instance.required_cells} cells with {len(team)} robot(s)"
            ),
            completion_lower_bound_epochs=stage.lb,
            solve_time_s=round(stage.clock.elapsed(), 4),
        ), None
    plan = Solution.from_paths(instance, exact.paths, exact.robots)
    how = "exhaustive search over joint states"
    elapsed = stage.clock.elapsed()
    return feasible_trial(instance, team, plan, plan.completion_epochs, elapsed, None, how), plan


def _exhaustive(
    instance: Instance,
    team: tuple[Robot, ...],
    goal: str,
    limits: PlannerLimits,
    stop: Stopper,
    known_coverage: int = 1,
    known_completion: int | None = None,
) -> ExactAnswer | None:
    """The exact state search, where the instance is small enough to try it."""
    if instance.grid.free_count > limits.exhaustive_max_cells or len(team) > limits.exhaustive_max_robots:
        return None
    return search(
        instance,
        team,
        goal=goal,
        max_states=limits.exhaustive_max_states,
        stop=stop,
        known_coverage=known_coverage,
        known_completion=known_completion,
    )


def _beyond_limits(
    instance: Instance,
    team: tuple[Robot, ...],
    best: Solution | None,
    lb: int,
    elapsed_s: float,
    explored: int,
    too_large: str,
    source: str,
) -> tuple[Trial, Solution | None]:
    """The exact model is not built (``too_large`` says why): the constructive plan, or "unknown"."""
    if best is not None:
        how = f"{source}; {too_large}"
        return feasible_trial(instance, team, best, lb, elapsed_s, None, how), best
    return Trial(
        **who(instance, team),
        outcome="unknown",
        reason=(
            f"the constructive plan explores {explored} of {instance.required_cells} cells and {too_large}"
        ),
        completion_lower_bound_epochs=lb,
        solve_time_s=round(elapsed_s, 4),
    ), None


@dataclass
class _Coverage:
    """The best-effort plan of one team so far and the proven bound on its coverage."""

    best: Solution | None
    upper: int

    def explored(self) -> int:
        return explored(self.best)


@dataclass
class _CoverageStops:
    """The coverage stage's stoppers: the first constructive plan runs under the search's alone
    (however short the coverage time limit, the answer has a real best-effort plan); everything
    after it under ``solver.coverage_time_limit_s`` from then, never past the search's deadline."""

    search: Stopper
    limit_s: float
    own: Stopper | None = None

    def construct(self) -> Stopper:
        return self.search if self.own is None else self.own

    def exact(self) -> Stopper:
        if self.own is None:
            self.own = coverage_stopper(self.search, self.limit_s)
        return self.own


def explored(solution: Solution | None) -> int:
    """Cells a plan explores by t_N (0 without a plan)."""
    return solution.replay.explored_by_instant[-1] if solution is not None else 0


def best_coverage(
    instance: Instance, bound: ExplorationBound, limits: PlannerLimits, stop: Stopper
) -> tuple[Solution | None, int]:
    """The most cells any fleet can explore by t_N, and a proven upper bound on it.

    More robots never explore less (an extra robot may stay at its start), so the best fleet is
    one of the :func:`coverage_teams`: every robot, or, when the launch points take fewer, every
    way of filling them. Each team whose bound exceeds the best plan so far is planned in turn,
    highest bound first; the answer's bound is the largest of the teams' bounds.

    It runs after the fleet search has proven that no fleet size suffices, for at most
    ``solver.coverage_time_limit_s`` (and never past the search's deadline): then the best plan
    and the bound found so far, which the plan reports as such. Only the search's own deadline
    sets ``stop.reached`` (the plan's ``time_limit_reached``)."""
    teams = coverage_teams(instance, bound)
    if not teams:
        return None, 0
    upper = {team: bound.max_explored(team, instance.instants - 1) for team in teams}
    stops = _CoverageStops(stop, instance.scenario.solver.coverage_time_limit_s)
    best: Solution | None = None
    try:
        for team in teams:
            if upper[team] <= explored(best):
                continue  # settled: this team cannot beat the plan in hand
            found = _Coverage(None, upper[team])
            if not team:  # a replan with nobody left to plan: what is explored stays
                found.best = Solution.from_paths(instance, [], ())
                best, upper[team] = _more(best, found.best), found.explored()
                continue
            try:
                paper = instance.scenario.solver.formulation == "paper"
                if paper or not _default_coverage(instance, team, bound, limits, stops, found):
                    _robot_coverage(instance, team, bound, stops.exact(), found)
            finally:
                best = _more(best, found.best)
                upper[team] = max(found.upper, found.explored())
    except DeadlineReached:
        pass  # what was found so far is the answer, with its proven bound
    stop.deadline_passed()  # the search's deadline, if it passed meanwhile
    return best, max(max(upper.values()), explored(best))


def coverage_teams(instance: Instance, bound: ExplorationBound) -> list[tuple[Robot, ...]]:
    """The fleets among which the most cells are explored: every robot of each kind whose battery
    lasts the horizon (a robot that cannot pay the fixed draw to t_N is in no plan), or, when the
    launch points take fewer robots than that, every composition that fills them. Highest
    coverage bound first, then the search's order (more of the earlier kinds)."""
    survivors = [
        k.available if bound.team_survives(instance.robots(_one(instance, i))) else 0
        for i, k in enumerate(instance.kinds)
    ]
    capacity = instance.launch_capacity
    if capacity is None or capacity >= sum(survivors):
        counts = [tuple(survivors)]
    else:
        ranges = [range(n + 1) for n in survivors]
        counts = [c for c in itertools.product(*ranges) if sum(c) == capacity]
        counts.sort(key=lambda c: tuple(-n for n in c))
    teams = [instance.robots(c) for c in counts]
    if not instance.replanning:
        teams = [t for t in teams if t]
    last = instance.instants - 1
    teams.sort(key=lambda t: -bound.max_explored(t, last))
    return teams


def _one(instance: Instance, kind: int) -> tuple[int, ...]:
    return tuple(1 if i == kind else 0 for i in range(len(instance.kinds)))


def coverage_stopper(stop: Stopper, limit_s: float) -> Stopper:
    """The search's stop request, with a deadline ``limit_s`` from now or the search's, if sooner."""
    own = time.monotonic() + limit_s
    deadline = own if stop.deadline is None else min(own, stop.deadline)
    return Stopper(stop.should_stop, deadline)


def _default_coverage(
    instance: Instance,
    team: tuple[Robot, ...],
    bound: ExplorationBound,
    limits: PlannerLimits,
    stops: _CoverageStops,
    found: _Coverage,
) -> bool:
    """Constructive plan, state search, flow relaxation; True when that settles the coverage."""
    built = _construct(instance, team, limits, stops.construct())
    found.best = Solution.from_paths(instance, built.paths, team)
    if found.explored() >= found.upper:
        return True
    stop = stops.exact()
    stop.check()
    exact = _exhaustive(instance, team, "coverage", limits, stop, known_coverage=found.explored())
    if exact is not None:
        if exact.paths is not None:
            found.best = _more(found.best, Solution.from_paths(instance, exact.paths, exact.robots))
        found.upper = exact.max_explored
        return True
    stop.check()
    if exact_model_limit(instance, team, limits) is not None:
        return True
    if not flow_model_applies(instance, team):
        return False
    outcome, relaxed = solve_flow_model(instance, team, bound, "coverage", found.best, stop)
    found.upper = _floor_bound(outcome, found.upper)
    found.best = _more(found.best, relaxed)
    if found.explored() >= found.upper or cannot_bind(instance, team):
        return True
    return robot_model_too_large(instance, len(team), limits)


def _robot_coverage(
    instance: Instance, team: tuple[Robot, ...], bound: ExplorationBound, stop: Stopper, found: _Coverage
) -> None:
    outcome, solution = solve_robot_model(instance, team, bound, "coverage", found.best, stop)
    found.upper = _floor_bound(outcome, found.upper)
    found.best = _more(found.best, solution)
    if found.best is not None and outcome.status == "optimal":
        found.upper = found.explored()


def _floor_bound(outcome: SolveOutcome, upper: int) -> int:
    bound = outcome.stats.best_bound
    if outcome.status == "optimal" and outcome.stats.objective is not None:
        bound = outcome.stats.objective
    return upper if bound is None else min(upper, math.floor(bound + 1e-6))


def _more(a: Solution | None, b: Solution | None) -> Solution | None:
    if a is None or b is None:
        return a or b
    return b if b.replay.explored_by_instant[-1] > a.replay.explored_by_instant[-1] else a
