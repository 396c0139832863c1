"""The fleet search: Algorithm 1 of the paper, with proofs kept honest.

R = 1, 2, ... TFS: the first R whose RP(T, R, kappa) is feasible is the answer. A fleet size is
ruled out either by a counting bound (:mod:`app.planner.bounds`) or by the solver's proof of
infeasibility. A trial stopped by its time limit without a solution is "unknown": the search goes
on to R + 1 (feasibility is monotone in R), but the answer is then not proven minimal.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from app.planner.bounds import ExplorationBound, describe_infeasibility, exploration_bound
from app.planner.errors import PlanningCanceled, SolverFailure
from app.planner.instance import Instance, build_instance, check_model_size
from app.planner.limits import PlannerLimits
from app.planner.model import Objective, build_model, robot_paths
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
    check_model_size(build_instance(scenario, profiles=profiles, limits=limits), limits)


def _solve_rp(
    instance: Instance, robots: int, bound: ExplorationBound, objective: Objective
) -> tuple[SolveOutcome, list[list[int]] | None]:
    opts = instance.scenario.solver
    started = time.perf_counter()
    model = build_model(instance, robots, bound, objective)
    built = time.perf_counter() - started
    outcome = solve(
        model, SolveOptions(opts.time_limit_s, opts.mip_rel_gap, opts.threads), build_time_s=built
    )
    paths = robot_paths(model, robots, instance.instants) if outcome.has_solution else None
    if paths is not None and any(c < 0 for path in paths for c in path):
        raise SolverFailure("the solver's solution leaves a robot without a position")
    return outcome, paths


def _trial_from_solve(
    instance: Instance, robots: int, outcome: SolveOutcome, solution: Solution | None, lb: int
) -> Trial:
    stats = outcome.stats
    solve_time = stats.wall_time_s + stats.build_time_s
    if outcome.status == "infeasible":
        return Trial(
            fleet_size=robots,
            outcome="infeasible",
            reason=f"HiGHS proved RP infeasible with {robots} robots",
            completion_lower_bound_epochs=lb,
            solve_time_s=solve_time,
            solver=stats,
        )
    if solution is None:
        return Trial(
            fleet_size=robots,
            outcome="unknown",
            reason=(
                f"time limit {instance.scenario.solver.time_limit_s:g} s reached with neither a "
                "plan nor a proof of infeasibility"
            ),
            completion_lower_bound_epochs=lb,
            solve_time_s=solve_time,
            solver=stats,
        )
    proven = outcome.status == "optimal"
    best_lb = lb
    if stats.best_bound is not None:
        best_lb = max(lb, math.ceil(stats.best_bound - 1e-6))
    if solution.completion_epochs <= best_lb:
        proven = True
    reason = (
        f"optimal: completion {solution.completion_epochs} epochs"
        if proven
        else (f"time limit reached with a plan of {solution.completion_epochs} epochs; lower bound {best_lb}")
    )
    return Trial(
        fleet_size=robots,
        outcome="optimal" if proven else "feasible",
        reason=reason,
        completion_epochs=solution.completion_epochs,
        completion_s=solution.completion_epochs * instance.epoch_s,
        completion_lower_bound_epochs=solution.completion_epochs if proven else best_lb,
        explored_fraction_by_instant=[
            round(n / instance.grid.free_count, 6) for n in solution.replay.explored_by_instant
        ],
        solve_time_s=solve_time,
        solver=stats,
    )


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
        lb = bound.completion_lower_bound(robots, k) or 0
        outcome, paths = _solve_rp(instance, robots, bound, "completion")
        solution = Solution.from_paths(instance, paths) if paths is not None else None
        trial = _trial_from_solve(instance, robots, outcome, solution, lb)
        trials.append(trial)
        report(None)
        if solution is not None:
            answer = solution
            break

    best_effort: Solution | None = None
    coverage_bound: int | None = None
    if answer is None:
        check_stop()
        coverage_bound = bound.max_explored(instance.fleet_available, last)
        if bound.survives_horizon:
            outcome, paths = _solve_rp(instance, instance.fleet_available, bound, "coverage")
            if paths is not None:
                best_effort = Solution.from_paths(instance, paths)
            if outcome.stats.best_bound is not None:
                coverage_bound = min(coverage_bound, int(outcome.stats.best_bound + 1e-6))
            if best_effort is not None and outcome.status == "optimal":
                coverage_bound = best_effort.replay.explored_by_instant[-1]
    return assemble_plan(
        instance,
        trials,
        answer,
        best_effort=best_effort,
        coverage_upper_bound=coverage_bound,
        wall_time_s=time.perf_counter() - started,
    )
