"""Turn a solution (joint paths replayed by :mod:`app.planner.compile.solution`) and the trials
of the fleet search into a :class:`Plan`."""

from __future__ import annotations

from app.planner.compile.compositions import count_compositions
from app.planner.compile.instance import Instance
from app.planner.compile.robots import composition_cost, sent_composition
from app.planner.compile.solution import Solution
from app.planner.types.plan import (
    CellPoint,
    CompositionEntry,
    GridSummary,
    Infeasibility,
    LaunchPointPlan,
    PathPoint,
    Plan,
    PlanStatus,
    RobotPlan,
    TimelinePoint,
    Trial,
)
from app.planner.types.timebase import clock_time


def _cell_point(instance: Instance, cell: int) -> CellPoint:
    col, row = instance.grid.cells[cell]
    x, y = instance.grid.centre_m(cell)
    return CellPoint(col=col, row=row, x_m=x, y_m=y)


def _robot_ids(instance: Instance, solution: Solution) -> list[int]:
    """Robots in the field keep their id; robots sent are numbered on from ``first_robot_id``
    (1, 2, ... for a mission), in the plan's order."""
    ids: list[int] = []
    fresh = instance.first_robot_id
    for robot in solution.robots:
        if robot.robot_id is not None:
            ids.append(robot.robot_id)
        else:
            ids.append(fresh)
            fresh += 1
    return ids


def _clock(instance: Instance, time_s: float) -> str | None:
    start = instance.scenario.start_time
    return clock_time(start, time_s) if start is not None else None


def robot_plans(instance: Instance, solution: Solution) -> list[RobotPlan]:
    grid = instance.grid
    robots = []
    ids = _robot_ids(instance, solution)
    for r, path in enumerate(solution.paths):
        points = []
        for t, c in enumerate(path):
            col, row = grid.cells[c]
            x, y = grid.centre_m(c)
            time_s = instance.time_s(t)
            points.append(
                PathPoint(
                    instant=t + 1,
                    time_s=time_s,
                    time=_clock(instance, time_s),
                    col=col,
                    row=row,
                    x_m=x,
                    y_m=y,
                )
            )
        battery = [round(b, 6) for b in solution.replay.battery_j[r]]
        kind = instance.kinds[solution.robots[r].kind]
        robots.append(
            RobotPlan(
                robot_id=ids[r],
                profile=kind.name,
                launch_point=_launch_name(instance, path[0]),
                path=points,
                battery_j=battery,
                # From the rounded series, so that it equals battery_j[0] - battery_j[-1] as shown.
                energy_used_j=round(battery[0] - battery[-1], 6),
                cells_explored=solution.replay.first_explorations[r],
            )
        )
    return robots


def _timeline(instance: Instance, solution: Solution | None) -> list[TimelinePoint]:
    free = instance.grid.free_count
    if solution is None:
        return []  # no plan: nothing to show over time
    counts = solution.replay.explored_by_instant
    return [
        TimelinePoint(
            instant=t + 1,
            time_s=instance.time_s(t),
            time=_clock(instance, instance.time_s(t)),
            explored_cells=n,
            explored_fraction=round(n / free, 6),
        )
        for t, n in enumerate(counts)
    ]


def every_composition_ruled_out(instance: Instance, trials: list[Trial]) -> bool:
    """Every composition the search may try was tried and proven infeasible: "infeasible"."""
    decided = ("infeasible", "infeasible_by_bound")
    return len(trials) == count_compositions(instance) and all(t.outcome in decided for t in trials)


def _explained(instance: Instance, why: Infeasibility) -> str:
    """The explanation in a sentence or two."""
    if why.no_trt_suffices:
        trt = " No TRT, however long, meets ERR with this fleet (proven)."
    elif why.shortest_trt_s is not None:
        shorter = why.shortest_trt_s < instance.scenario.target_response_time_s
        trt = (
            f" With every robot, ERR is met with a TRT of {why.shortest_trt_s:g} s"
            + (" (shorter: the batteries then need not last as long)" if shorter else "")
            + (
                " (the shortest, proven)."
                if why.shortest_trt_proven
                else f" (found; at least {why.shortest_trt_lower_bound_s:g} s is proven)."
            )
        )
    elif why.shortest_trt_lower_bound_s is not None:
        trt = (
            f" No plan with every robot met ERR with a TRT up to {why.trt_search_limit_s:g} s; at least "
            f"{why.shortest_trt_lower_bound_s:g} s is proven."
        )
    else:
        trt = ""
    proven = "proven" if why.binding_resource_proven else "not proven"
    return f"{trt} Binding: {why.binding_resource} ({proven}: {why.binding_reason})."


def assemble_plan(
    instance: Instance,
    trials: list[Trial],
    answer_trial: Trial | None,
    answer: Solution | None,
    *,
    minimal: bool,
    fleet_lower_bound: int,
    best_effort: Solution | None,
    coverage_upper_bound: int | None,
    wall_time_s: float,
    time_limit_reached: bool = False,
    infeasibility: Infeasibility | None = None,
) -> Plan:
    """``answer_trial`` decided the answer (its plan ``answer``); ``minimal``: every composition
    before it in the search's order is ruled out; ``fleet_lower_bound``: the fewest robots of a
    composition not ruled out."""
    grid = instance.grid
    free = grid.free_count
    k = instance.required_cells
    shown = answer or best_effort
    status: PlanStatus
    what = "fleet sizes" if len(instance.kinds) == 1 else "compositions"
    if answer is not None and answer_trial is not None:
        optimal_completion = answer_trial.outcome == "optimal" and not _tie_open(trials, answer_trial)
        status = "optimal" if minimal and optimal_completion else "feasible"
        completion = answer.completion_epochs
        completion_lb = answer_trial.completion_lower_bound_epochs
        message = (
            f"{_robots_phrase(instance, answer_trial)} explore {k} of {free} cells "
            f"({instance.scenario.exploration_rate:.0%}) in {completion} epochs "
            + (
                f"after the replan (at {instance.time_s(completion):g} s since deployment)."
                if instance.replanning
                else f"({instance.time_s(completion):g} s)."
            )
        )
        if not minimal:
            if len(instance.kinds) == 1:
                message += (
                    f" Not proven minimal: fleet sizes {fleet_lower_bound}..{answer_trial.fleet_size - 1} "
                    "are undecided within the time limit."
                )
            else:
                message += (
                    f" Not proven first in {instance.objective} order: some {what} before it are undecided."
                )
        elif not optimal_completion:
            message += f" Completion not proven optimal (lower bound {completion_lb} epochs)."
    else:
        completion = None
        completion_lb = None
        proven_all = every_composition_ruled_out(instance, trials)
        status = "infeasible" if proven_all else "unknown"
        if proven_all and instance.replanning:
            left = len(instance.field)
            message = (
                f"The {left} robot(s) that continue and at most {instance.fleet_available} more "
                f"cannot explore {k} of {free} cells within {instance.scenario.target_response_time_s:g} s."
            )
        elif proven_all:
            message = (
                f"No fleet of at most {instance.fleet_available} robots explores {k} of {free} "
                f"cells within {instance.scenario.target_response_time_s:g} s."
            )
        else:
            message = (
                f"No plan found, and not every one of the {what} could be ruled out within the time limit."
            )
    explored = shown.replay.explored_by_instant[-1] if shown else 0
    max_fraction = None
    max_fraction_ub = None
    if answer is None:
        max_fraction = round(explored / free, 6) if best_effort else None
        if coverage_upper_bound is not None:
            max_fraction_ub = round(coverage_upper_bound / free, 6)
        if best_effort is not None:
            sent = len(best_effort.paths)
            if sent == 0:
                so_far = f"{explored} cells explored so far ({explored / free:.1%})"
                message += f" No robot is left: the {so_far} are all."
            else:
                who = f"All {sent}" if sent == instance.fleet_available + len(instance.field) else str(sent)
                message += f" {who} robots can explore {explored} cells ({explored / free:.1%})" + (
                    "."
                    if coverage_upper_bound == explored
                    else f"; at most {coverage_upper_bound} cells is proven."
                )
        elif coverage_upper_bound == 0:
            max_fraction = 0.0
            max_fraction_ub = 0.0
            message += " The robots' batteries cannot last the horizon."
    if infeasibility is not None:
        message += _explained(instance, infeasibility)
    if time_limit_reached:
        message += " The search's time budget was reached: what is not proven might improve with more time."
    return Plan(
        scenario_name=instance.scenario.name,
        status=status,
        feasible=answer is not None,
        fleet_size=answer_trial.fleet_size if answer_trial else None,
        fleet_size_proven_minimal=minimal and answer is not None,
        fleet_size_lower_bound=fleet_lower_bound,
        optimal=status == "optimal",
        total_fleet_size=instance.fleet_available,
        profile=instance.kinds[0].profile if len(instance.kinds) == 1 else None,
        profiles=[kind.profile for kind in instance.kinds],
        objective=instance.objective,
        composition=_composition(instance, shown),
        total_cost=_total_cost(instance, shown),
        launch_points=_launch_points(instance, shown),
        grid=GridSummary(
            cols=grid.cols,
            rows=grid.rows,
            cell_size_m=grid.cell_size_m,
            free_cells=free,
            required_cells=k,
            instants=instance.instants,
            epoch_s=instance.epoch_s,
            horizon_s=instance.time_s(instance.instants - 1),
        ),
        start=_cell_point(instance, instance.launch[0].cell)
        if instance.scenario.launch_points is None
        else None,
        exploration_rate=instance.scenario.exploration_rate,
        target_response_time_s=instance.scenario.target_response_time_s,
        energy_horizon=instance.energy_horizon,
        start_time=instance.scenario.start_time,
        completion_epochs=completion,
        completion_s=instance.time_s(completion) if completion is not None else None,
        completion_lower_bound_epochs=completion_lb,
        explored_cells=explored,
        explored_area_m2=explored * grid.cell_size_m**2,
        explored_fraction=round(explored / free, 6),
        max_explorable_fraction=max_fraction,
        max_explorable_fraction_upper_bound=max_fraction_ub,
        timeline=_timeline(instance, shown),
        robots=robot_plans(instance, shown) if shown else [],
        trials=trials,
        infeasibility=infeasibility,
        message=message,
        scenario=instance.scenario.model_dump(mode="json", exclude_none=True),
        time_limit_reached=time_limit_reached,
        wall_time_s=round(wall_time_s, 4),
    )


def _launch_name(instance: Instance, cell: int) -> str | None:
    if instance.scenario.launch_points is None:
        return None
    return next((p.name for p in instance.launch if p.cell == cell), None)


def _counts(instance: Instance, solution: Solution) -> tuple[int, ...]:
    return sent_composition(len(instance.kinds), solution.robots)


def _composition(instance: Instance, solution: Solution | None) -> list[CompositionEntry] | None:
    """Mixed fleets and replans: the robots sent of each entry."""
    if (len(instance.kinds) == 1 and not instance.replanning) or solution is None:
        return None
    counts = _counts(instance, solution)
    return [
        CompositionEntry(profile=kind.name, count=n, available=kind.available, cost_each=float(kind.cost))
        for kind, n in zip(instance.kinds, counts, strict=True)
    ]


def _total_cost(instance: Instance, solution: Solution | None) -> float | None:
    if (len(instance.kinds) == 1 and not instance.replanning) or solution is None:
        return None
    return float(composition_cost(instance.kinds, _counts(instance, solution)))


def _launch_points(instance: Instance, solution: Solution | None) -> list[LaunchPointPlan] | None:
    if instance.scenario.launch_points is None:
        return None
    points = []
    for point in instance.launch:
        col, row = instance.grid.cells[point.cell]
        x, y = instance.grid.centre_m(point.cell)
        starting = 0 if solution is None else sum(1 for path in solution.paths if path[0] == point.cell)
        points.append(
            LaunchPointPlan(
                name=point.name or "",
                col=col,
                row=row,
                x_m=x,
                y_m=y,
                max_robots=point.max_robots,
                robots=starting,
            )
        )
    return points


def _robots_phrase(instance: Instance, trial: Trial) -> str:
    if instance.replanning and trial.composition is not None:
        added = [f"{n} {kind.name}" for kind, n in zip(instance.kinds, trial.composition, strict=True) if n]
        sent = sum(trial.composition)
        kept = trial.fleet_size - sent
        if not added:
            return f"{trial.fleet_size} robot(s) (all continuing, none added)"
        return (
            f"{trial.fleet_size} robot(s) ({kept} continuing, {', '.join(added)} added; cost {trial.cost:g})"
        )
    if trial.composition is None:
        return f"{trial.fleet_size} robot(s)"
    parts = [f"{n} {kind.name}" for kind, n in zip(instance.kinds, trial.composition, strict=True) if n]
    return f"{trial.fleet_size} robot(s) ({', '.join(parts)}; cost {trial.cost:g})"


def _tie_open(trials: list[Trial], answer: Trial) -> bool:
    """A composition with the answer's key (tried after it) that might complete earlier."""
    after = trials[trials.index(answer) + 1 :]
    best = answer.completion_epochs
    return any(
        t.outcome in ("unknown", "feasible")
        and (
            t.completion_lower_bound_epochs is None or best is None or t.completion_lower_bound_epochs < best
        )
        for t in after
    )
