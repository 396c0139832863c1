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

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from app.planner.bounds import ExplorationBound, describe_infeasibility, exploration_bound
from app.planner.construct import construct
from app.planner.errors import PlanningCanceled, SolverFailure
from app.planner.instance import Instance, build_instance, check_model_size, paper_model_binaries
from app.planner.limits import PlannerLimits
from app.planner.model import Objective, build_model, robot_paths, set_start_values
from app.planner.plan import Plan, Trial
from app.planner.plan_builder import Solution, assemble_plan
from app.planner.profiles import EnergyProfile
from app.planner.scenario import Scenario
from app.planner.solve import SolveOptions, SolveOutcome, solve


@dataclass(frozen=True)
class SearchProgress:
    """Reported before each trial and after each one."""

    trying_fleet_size: int | None
    trials: list[Trial] = field(default_factory=list)


ProgressCallback = Callable[[SearchProgress], None]
StopCallback = Callable[[], bool]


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


def _solve_rp(
    instance: Instance,
    robots: int,
    bound: ExplorationBound,
    objective: Objective,
    start: list[list[int]] | None = None,
) -> tuple[SolveOutcome, Solution | None]:
    opts = instance.scenario.solver
    started = time.perf_counter()
    model = build_model(instance, robots, bound, objective)
    if start is not None:
        set_start_values(model, instance, start)
    built = time.perf_counter() - started
    outcome = solve(
        model,
        SolveOptions(opts.time_limit_s, opts.mip_rel_gap, opts.threads),
        build_time_s=built,
        warm_start=start is not None,
    )
    if not outcome.has_solution:
        return outcome, None
    paths = robot_paths(model, robots, instance.instants)
    if any(c < 0 for path in paths for c in path):
        raise SolverFailure("the solver's solution leaves a robot without a position")
    return outcome, Solution.from_paths(instance, paths)


def _lower_bound_from(stats_bound: float | None, lb: int) -> int:
    if stats_bound is None:
        return lb
    return max(lb, math.ceil(stats_bound - 1e-6))


def _fractions(instance: Instance, solution: Solution) -> list[float]:
    free = instance.grid.free_count
    return [round(n / free, 6) for n in solution.replay.explored_by_instant]


def _feasible_trial(
    instance: Instance,
    robots: int,
    solution: Solution,
    lb: int,
    solve_time_s: float,
    outcome: SolveOutcome | None,
    how: str,
) -> Trial:
    proven = solution.completion_epochs <= lb or (outcome is not None and outcome.status == "optimal")
    best_lb = solution.completion_epochs if proven else lb
    if proven:
        reason = f"optimal: completion {solution.completion_epochs} epochs ({how})"
    else:
        reason = (
            f"plan of {solution.completion_epochs} epochs ({how}); completion lower bound {best_lb} "
            "epochs, not proven optimal"
        )
    return Trial(
        fleet_size=robots,
        outcome="optimal" if proven else "feasible",
        reason=reason,
        completion_epochs=solution.completion_epochs,
        completion_s=solution.completion_epochs * instance.epoch_s,
        completion_lower_bound_epochs=best_lb,
        explored_fraction_by_instant=_fractions(instance, solution),
        solve_time_s=round(solve_time_s, 4),
        solver=outcome.stats if outcome else None,
    )


def _milp_trial(
    instance: Instance,
    robots: int,
    bound: ExplorationBound,
    lb: int,
    start: Solution | None,
    elapsed_s: float,
) -> tuple[Trial, Solution | None]:
    ordered = _symmetry_order(start) if start is not None else None
    outcome, solution = _solve_rp(instance, robots, bound, "completion", ordered)
    stats = outcome.stats
    solve_time = elapsed_s + stats.wall_time_s + stats.build_time_s
    if outcome.status == "infeasible":
        return Trial(
            fleet_size=robots,
            outcome="infeasible",
            reason=f"HiGHS proved RP infeasible with {robots} robot(s)",
            completion_lower_bound_epochs=lb,
            solve_time_s=round(solve_time, 4),
            solver=stats,
        ), None
    if solution is None and start is not None:
        solution = start  # HiGHS kept no incumbent; the constructive plan stands
    if solution is None:
        return Trial(
            fleet_size=robots,
            outcome="unknown",
            reason=(
                f"time limit {instance.scenario.solver.time_limit_s:g} s reached with neither a "
                "plan nor a proof of infeasibility"
            ),
            completion_lower_bound_epochs=lb,
            solve_time_s=round(solve_time, 4),
            solver=stats,
        ), None
    if start is not None and start.completion_epochs < solution.completion_epochs:
        solution = start
    how = "MILP" if start is None else "MILP from the constructive plan"
    best_lb = _lower_bound_from(stats.best_bound, lb)
    return _feasible_trial(instance, robots, solution, best_lb, solve_time, outcome, how), solution


def _symmetry_order(solution: Solution) -> list[list[int]]:
    """Robots sorted by cells explored first (non-increasing): the model's symmetry order."""
    order = sorted(range(len(solution.paths)), key=lambda r: -solution.replay.first_explorations[r])
    return [solution.paths[r] for r in order]


def _trial(
    instance: Instance, robots: int, bound: ExplorationBound, limits: PlannerLimits
) -> tuple[Trial, Solution | None]:
    k = instance.required_cells
    lb = bound.completion_lower_bound(robots, k) or 0
    if instance.scenario.solver.formulation == "paper":
        return _milp_trial(instance, robots, bound, lb, None, 0.0)
    started = time.perf_counter()
    built = construct(
        instance,
        robots,
        seed=instance.scenario.solver.seed,
        time_budget_s=min(limits.construct_time_s, instance.scenario.solver.time_limit_s),
        target_completion=lb,
    )
    heuristic = Solution.from_paths(instance, built.paths) if built.reached_target else None
    elapsed = time.perf_counter() - started
    if heuristic is not None and heuristic.completion_epochs <= lb:
        how = f"constructive plan meets the counting lower bound of {lb} epochs"
        return _feasible_trial(instance, robots, heuristic, lb, elapsed, None, how), heuristic
    binaries = paper_model_binaries(instance, robots)
    if binaries <= limits.max_exact_binaries:
        return _milp_trial(instance, robots, bound, lb, heuristic, elapsed)
    if heuristic is not None:
        how = f"constructive plan; the model ({binaries} binaries) is too large to close the gap"
        return _feasible_trial(instance, robots, heuristic, lb, elapsed, None, how), heuristic
    return Trial(
        fleet_size=robots,
        outcome="unknown",
        reason=(
            f"the constructive plan explores {built.explored_by_instant[-1]} of {k} cells and the "
            f"model ({binaries} binaries) is above the exact limit {limits.max_exact_binaries}"
        ),
        completion_lower_bound_epochs=lb,
        solve_time_s=round(elapsed, 4),
    ), None


def _best_coverage(
    instance: Instance, bound: ExplorationBound, limits: PlannerLimits
) -> tuple[Solution | None, int]:
    """The most cells all TFS robots can explore by t_N, and a proven upper bound on it."""
    robots = instance.fleet_available
    last = instance.instants - 1
    upper = bound.max_explored(robots, last)
    if not bound.survives_horizon:
        return None, 0
    best: Solution | None = None
    if instance.scenario.solver.formulation == "default":
        built = construct(
            instance,
            robots,
            seed=instance.scenario.solver.seed,
            time_budget_s=min(limits.construct_time_s, instance.scenario.solver.time_limit_s),
        )
        best = Solution.from_paths(instance, built.paths)
        if best.replay.explored_by_instant[-1] >= upper:
            return best, upper
        if paper_model_binaries(instance, robots) > limits.max_exact_binaries:
            return best, upper
    start = _symmetry_order(best) if best is not None else None
    outcome, solution = _solve_rp(instance, robots, bound, "coverage", start)
    if solution is not None and (
        best is None or solution.replay.explored_by_instant[-1] > best.replay.explored_by_instant[-1]
    ):
        best = solution
    if outcome.stats.best_bound is not None:
        upper = min(upper, math.floor(outcome.stats.best_bound + 1e-6))
    if best is not None and outcome.status == "optimal":
        upper = best.replay.explored_by_instant[-1]
    return best, upper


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

    def check_stop() -> None:
        if should_stop is not None and should_stop():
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
        trial, solution = _trial(instance, robots, bound, limits)
        trials.append(trial)
        report(None)
        if solution is not None:
            answer = solution
            break

    best_effort: Solution | None = None
    coverage_bound: int | None = None
    if answer is None:
        check_stop()
        best_effort, coverage_bound = _best_coverage(instance, bound, limits)
    return assemble_plan(
        instance,
        trials,
        answer,
        best_effort=best_effort,
        coverage_upper_bound=coverage_bound,
        wall_time_s=time.perf_counter() - started,
    )
