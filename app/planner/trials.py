"""Deciding one fleet size R: is RP(T, R, kappa) feasible, and how fast can R robots finish?

"paper" formulation: the per-robot RP MILP of :mod:`app.planner.model`, as the paper states it
(with the valid strengthenings of that module).

"default" formulation, cheapest proof first:
1. the constructive plan (:mod:`app.planner.construct`); meeting the counting lower bound on
   completion proves it optimal;
2. the aggregated arc-flow relaxation (:mod:`app.planner.flow_model`), started from the
   constructive plan: "infeasible" and its optimum are valid for RP, and when batteries cannot
   bind (or its decomposed paths pass the energy replay) its plan is optimal for RP;
3. only when energy binds and a gap is left, the per-robot RP MILP from the best plan so far.
Models larger than ``PlannerLimits.max_exact_binaries`` are not built; the gap is reported.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from app.planner.bounds import ExplorationBound
from app.planner.construct import construct
from app.planner.errors import SolverFailure
from app.planner.exhaustive import ExactAnswer, search
from app.planner.flow_model import (
    build_flow_model,
    decompose,
    energy_cannot_bind,
    flow_model_size,
    set_flow_start,
)
from app.planner.instance import Instance, paper_model_binaries
from app.planner.limits import PlannerLimits
from app.planner.model import Objective, build_model, robot_paths, set_start_values
from app.planner.plan import SolverStats, Trial
from app.planner.plan_builder import Solution
from app.planner.solve import SolveOptions, SolveOutcome, solve
from app.planner.stopping import StopCallback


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
    return SolveOptions(limit, opts.mip_rel_gap, opts.threads)


def symmetry_order(solution: Solution) -> list[list[int]]:
    """Robots sorted by cells explored first (non-increasing): the RP model's symmetry order."""
    order = sorted(range(len(solution.paths)), key=lambda r: -solution.replay.first_explorations[r])
    return [solution.paths[r] for r in order]


def solve_robot_model(
    instance: Instance,
    robots: int,
    bound: ExplorationBound,
    objective: Objective,
    start: Solution | None,
    stop: StopCallback | None,
    remaining_s: float | None = None,
) -> tuple[SolveOutcome, Solution | None]:
    """The per-robot RP MILP (optionally from a MIP start); its best plan, replayed."""
    clock = _Clock.start()
    model = build_model(instance, robots, bound, objective)
    if start is not None:
        set_start_values(model, instance, symmetry_order(start))
    outcome = solve(
        model,
        _options(instance, remaining_s),
        clock.elapsed(),
        warm_start=start is not None,
        should_stop=stop,
    )
    if not outcome.has_solution:
        return outcome, None
    paths = robot_paths(model, robots, instance.instants)
    if any(c < 0 for path in paths for c in path):
        raise SolverFailure("the solver's solution leaves a robot without a position")
    return outcome, Solution.from_paths(instance, paths)


def solve_flow_model(
    instance: Instance,
    robots: int,
    bound: ExplorationBound,
    objective: Objective,
    start: Solution | None,
    stop: StopCallback | None,
) -> tuple[SolveOutcome, Solution | None]:
    """The aggregated flow relaxation; its plan if its decomposition passes the energy replay."""
    clock = _Clock.start()
    model = build_flow_model(instance, robots, bound, objective)
    if start is not None:
        set_flow_start(model, instance, start.paths)
    outcome = solve(
        model, _options(instance), clock.elapsed(), warm_start=start is not None, should_stop=stop
    )
    if not outcome.has_solution:
        return outcome, None
    try:
        return outcome, Solution.from_paths(instance, decompose(model, instance, robots))
    except SolverFailure:
        return outcome, None  # a robot's battery would run out: the relaxation is not a plan


def _ceil_bound(value: float | None, floor: int) -> int:
    return floor if value is None else max(floor, math.ceil(value - 1e-6))


def _fractions(instance: Instance, solution: Solution) -> list[float]:
    free = instance.grid.free_count
    return [round(n / free, 6) for n in solution.replay.explored_by_instant]


def feasible_trial(
    instance: Instance,
    robots: int,
    solution: Solution,
    lower_bound: int,
    elapsed_s: float,
    stats: SolverStats | None,
    how: str,
) -> Trial:
    proven = solution.completion_epochs <= lower_bound
    if proven:
        reason = f"optimal: completion {solution.completion_epochs} epochs ({how})"
    else:
        reason = (
            f"plan of {solution.completion_epochs} epochs ({how}); completion lower bound "
            f"{lower_bound} epochs, not proven optimal"
        )
    return Trial(
        fleet_size=robots,
        outcome="optimal" if proven else "feasible",
        reason=reason,
        completion_epochs=solution.completion_epochs,
        completion_s=solution.completion_epochs * instance.epoch_s,
        completion_lower_bound_epochs=solution.completion_epochs if proven else lower_bound,
        explored_fraction_by_instant=_fractions(instance, solution),
        solve_time_s=round(elapsed_s, 4),
        solver=stats,
    )


def _no_plan_trial(
    instance: Instance, robots: int, outcome: SolveOutcome, lower_bound: int, elapsed_s: float, model: str
) -> Trial:
    if outcome.status == "infeasible":
        return Trial(
            fleet_size=robots,
            outcome="infeasible",
            reason=f"HiGHS proved the {model} infeasible with {robots} robot(s)",
            completion_lower_bound_epochs=lower_bound,
            solve_time_s=round(elapsed_s, 4),
            solver=outcome.stats,
        )
    why = (
        "canceled"
        if outcome.interrupted
        else (f"time limit {instance.scenario.solver.time_limit_s:g} s reached")
    )
    return Trial(
        fleet_size=robots,
        outcome="unknown",
        reason=f"{why} with neither a plan nor a proof of infeasibility ({model})",
        completion_lower_bound_epochs=lower_bound,
        solve_time_s=round(elapsed_s, 4),
        solver=outcome.stats,
    )


def _best(a: Solution | None, b: Solution | None) -> Solution | None:
    if a is None:
        return b
    if b is None:
        return a
    return b if b.completion_epochs < a.completion_epochs else a


def paper_trial(
    instance: Instance, robots: int, bound: ExplorationBound, stop: StopCallback | None
) -> tuple[Trial, Solution | None]:
    lb = bound.completion_lower_bound(robots, instance.required_cells) or 0
    clock = _Clock.start()
    outcome, solution = solve_robot_model(instance, robots, bound, "completion", None, stop)
    if solution is None:
        return _no_plan_trial(instance, robots, outcome, lb, clock.elapsed(), "RP model"), None
    best_lb = (
        solution.completion_epochs
        if outcome.status == "optimal"
        else _ceil_bound(outcome.stats.best_bound, lb)
    )
    trial = feasible_trial(instance, robots, solution, best_lb, clock.elapsed(), outcome.stats, "RP MILP")
    return trial, solution


def default_trial(
    instance: Instance,
    robots: int,
    bound: ExplorationBound,
    limits: PlannerLimits,
    stop: StopCallback | None,
) -> tuple[Trial, Solution | None]:
    k = instance.required_cells
    lb = bound.completion_lower_bound(robots, k) or 0
    clock = _Clock.start()
    built = construct(
        instance,
        robots,
        seed=instance.scenario.solver.seed,
        time_budget_s=min(limits.construct_time_s, instance.scenario.solver.time_limit_s),
        target_completion=lb,
    )
    best = Solution.from_paths(instance, built.paths) if built.reached_target else None
    if best is not None and best.completion_epochs <= lb:
        how = f"constructive plan meets the counting lower bound of {lb} epochs"
        return feasible_trial(instance, robots, best, lb, clock.elapsed(), None, how), best

    exact = _exhaustive(instance, robots, "completion", limits)
    if exact is not None:
        if exact.paths is None:
            return Trial(
                fleet_size=robots,
                outcome="infeasible",
                reason=(
                    f"exhaustive search over joint states: at most {exact.max_explored} of "
                    f"{k} cells with {robots} robot(s)"
                ),
                completion_lower_bound_epochs=lb,
                solve_time_s=round(clock.elapsed(), 4),
            ), None
        exact_plan = Solution.from_paths(instance, exact.paths)
        return feasible_trial(
            instance,
            robots,
            exact_plan,
            exact_plan.completion_epochs,
            clock.elapsed(),
            None,
            "exhaustive search over joint states",
        ), exact_plan

    size = flow_model_size(instance)
    if size > limits.max_exact_binaries:
        return _beyond_limits(
            instance, robots, best, lb, clock.elapsed(), built.explored_by_instant[-1], size, limits
        )

    outcome, relaxed = solve_flow_model(instance, robots, bound, "completion", best, stop)
    if outcome.status == "infeasible":
        return _no_plan_trial(instance, robots, outcome, lb, clock.elapsed(), "flow relaxation"), None
    if outcome.status == "optimal" and outcome.stats.objective is not None:
        lb = max(lb, round(outcome.stats.objective))
    else:
        lb = _ceil_bound(outcome.stats.best_bound, lb)
    best = _best(best, relaxed)
    if best is not None and best.completion_epochs <= lb:
        return feasible_trial(
            instance, robots, best, lb, clock.elapsed(), outcome.stats, "flow relaxation, exact here"
        ), best
    if energy_cannot_bind(instance) or paper_model_binaries(instance, robots) > limits.max_exact_binaries:
        # Batteries cannot bind: the relaxation's bound is the best proof there is.
        if best is None:
            return _no_plan_trial(instance, robots, outcome, lb, clock.elapsed(), "flow relaxation"), None
        return feasible_trial(
            instance, robots, best, lb, clock.elapsed(), outcome.stats, "flow relaxation"
        ), best
    remaining = instance.scenario.solver.time_limit_s - outcome.stats.wall_time_s
    full, solution = solve_robot_model(instance, robots, bound, "completion", best, stop, remaining)
    final = _best(best, solution)
    if final is None:
        return _no_plan_trial(instance, robots, full, lb, clock.elapsed(), "RP model"), None
    if full.status == "optimal" and solution is not None:
        lb = max(lb, solution.completion_epochs)
    else:
        lb = _ceil_bound(full.stats.best_bound, lb)
    return feasible_trial(
        instance, robots, final, lb, clock.elapsed(), full.stats, "RP MILP from the best plan"
    ), final


def _exhaustive(instance: Instance, robots: int, goal: str, limits: PlannerLimits) -> ExactAnswer | None:
    """The exact state search, where the instance is small enough to try it."""
    if instance.grid.free_count > limits.exhaustive_max_cells or robots > limits.exhaustive_max_robots:
        return None
    budget = min(limits.exhaustive_time_s, instance.scenario.solver.time_limit_s / 2)
    return search(instance, robots, goal=goal, time_budget_s=budget)


def _beyond_limits(
    instance: Instance,
    robots: int,
    best: Solution | None,
    lb: int,
    elapsed_s: float,
    explored: int,
    size: int,
    limits: PlannerLimits,
) -> tuple[Trial, Solution | None]:
    if best is not None:
        how = f"constructive plan; the exact model ({size} integer variables) is above the limit"
        return feasible_trial(instance, robots, best, lb, elapsed_s, None, how), best
    return Trial(
        fleet_size=robots,
        outcome="unknown",
        reason=(
            f"the constructive plan explores {explored} of {instance.required_cells} cells and the "
            f"exact model ({size} integer variables) is above the limit {limits.max_exact_binaries}"
        ),
        completion_lower_bound_epochs=lb,
        solve_time_s=round(elapsed_s, 4),
    ), None


def best_coverage(
    instance: Instance, bound: ExplorationBound, limits: PlannerLimits, stop: StopCallback | None
) -> tuple[Solution | None, int]:
    """The most cells all TFS robots can explore by t_N, and a proven upper bound on it."""
    robots = instance.fleet_available
    upper = bound.max_explored(robots, instance.instants - 1)
    if not bound.survives_horizon:
        return None, 0
    best: Solution | None = None
    paper = instance.scenario.solver.formulation == "paper"
    if not paper:
        built = construct(
            instance,
            robots,
            seed=instance.scenario.solver.seed,
            time_budget_s=min(limits.construct_time_s, instance.scenario.solver.time_limit_s),
        )
        best = Solution.from_paths(instance, built.paths)
        if best.replay.explored_by_instant[-1] >= upper:
            return best, upper
        exact = _exhaustive(instance, robots, "coverage", limits)
        if exact is not None and exact.paths is not None:
            return _more(best, Solution.from_paths(instance, exact.paths)), exact.max_explored
        if flow_model_size(instance) > limits.max_exact_binaries:
            return best, upper
        outcome, relaxed = solve_flow_model(instance, robots, bound, "coverage", best, stop)
        upper = _floor_bound(outcome, upper)
        best = _more(best, relaxed) or best
        if best.replay.explored_by_instant[-1] >= upper or energy_cannot_bind(instance):
            return best, upper
        if paper_model_binaries(instance, robots) > limits.max_exact_binaries:
            return best, upper
    outcome, solution = solve_robot_model(instance, robots, bound, "coverage", best, stop)
    upper = _floor_bound(outcome, upper)
    best = _more(best, solution)
    if best is not None and outcome.status == "optimal":
        upper = best.replay.explored_by_instant[-1]
    return best, upper


def _floor_bound(outcome: SolveOutcome, upper: int) -> int:
    bound = outcome.stats.best_bound
    if outcome.status == "optimal" and outcome.stats.objective is not None:
        bound = outcome.stats.objective
    return upper if bound is None else min(upper, math.floor(bound + 1e-6))


def _more(a: Solution | None, b: Solution | None) -> Solution | None:
    if a is None or b is None:
        return a or b
    return b if b.replay.explored_by_instant[-1] > a.replay.explored_by_instant[-1] else a
