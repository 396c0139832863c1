"""Turn a solution (joint paths replayed by :mod:`app.planner.compile.solution`) and the trials
of the fleet search into a :class:`Plan`."""

from __future__ import annotations

from app.planner.compile.instance import Instance
from app.planner.compile.solution import Solution
from app.planner.types.plan import (
    CellPoint,
    GridSummary,
    PathPoint,
    Plan,
    PlanStatus,
    RobotPlan,
    TimelinePoint,
    Trial,
)


def _cell_point(instance: Instance, cell: int) -> CellPoint:
    col, row = instance.grid.cells[cell]
    x, y = instance.grid.centre_m(cell)
    return CellPoint(col=col, row=row, x_m=x, y_m=y)


def _robot_plans(instance: Instance, solution: Solution) -> list[RobotPlan]:
    grid = instance.grid
    robots = []
    for r, path in enumerate(solution.paths):
        points = []
        for t, c in enumerate(path):
            col, row = grid.cells[c]
            x, y = grid.centre_m(c)
            points.append(PathPoint(instant=t + 1, time_s=instance.time_s(t), col=col, row=row, x_m=x, y_m=y))
        battery = [round(b, 6) for b in solution.replay.battery_j[r]]
        robots.append(
            RobotPlan(
                robot_id=r + 1,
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
            explored_cells=n,
            explored_fraction=round(n / free, 6),
        )
        for t, n in enumerate(counts)
    ]


def assemble_plan(
    instance: Instance,
    trials: list[Trial],
    answer: Solution | None,
    *,
    best_effort: Solution | None,
    coverage_upper_bound: int | None,
    wall_time_s: float,
    time_limit_reached: bool = False,
) -> Plan:
    grid = instance.grid
    free = grid.free_count
    k = instance.required_cells
    ruled_out = 0
    for trial in trials:
        if trial.outcome not in ("infeasible", "infeasible_by_bound"):
            break
        ruled_out += 1
    lower_bound = ruled_out + 1
    shown = answer or best_effort
    status: PlanStatus
    answer_trial = trials[-1] if answer is not None else None
    if answer is not None and answer_trial is not None:
        minimal = lower_bound == answer_trial.fleet_size
        status = "optimal" if minimal and answer_trial.outcome == "optimal" else "feasible"
        completion = answer.completion_epochs
        completion_lb = answer_trial.completion_lower_bound_epochs
        message = (
            f"{answer_trial.fleet_size} robot(s) explore {k} of {free} cells "
            f"({instance.scenario.exploration_rate:.0%}) in {completion} epochs "
            f"({instance.time_s(completion):g} s)."
        )
        if not minimal:
            message += (
                f" Not proven minimal: fleet sizes {lower_bound}..{answer_trial.fleet_size - 1} "
                "are undecided within the time limit."
            )
        elif answer_trial.outcome != "optimal":
            message += f" Completion not proven optimal (lower bound {completion_lb} epochs)."
    else:
        minimal = False
        completion = None
        completion_lb = None
        proven_all = ruled_out == len(trials) == instance.fleet_available
        status = "infeasible" if proven_all else "unknown"
        if proven_all:
            message = (
                f"No fleet of at most {instance.fleet_available} robots explores {k} of {free} "
                f"cells within {instance.scenario.target_response_time_s:g} s."
            )
        else:
            message = "No plan found, and not every fleet size could be ruled out within the time limit."
    explored = shown.replay.explored_by_instant[-1] if shown else 0
    max_fraction = None
    max_fraction_ub = None
    if answer is None:
        max_fraction = round(explored / free, 6) if best_effort else None
        if coverage_upper_bound is not None:
            max_fraction_ub = round(coverage_upper_bound / free, 6)
        if best_effort is not None:
            message += (
                f" All {instance.fleet_available} robots can explore {explored} cells "
                f"({explored / free:.1%})"
                + (
                    "."
                    if coverage_upper_bound == explored
                    else f"; at most {coverage_upper_bound} cells is proven."
                )
            )
        elif coverage_upper_bound == 0:
            max_fraction = 0.0
            max_fraction_ub = 0.0
            message += " The robots' batteries cannot last the horizon."
    if time_limit_reached:
        message += " The search's time budget was reached: what is not proven might improve with more time."
    return Plan(
        scenario_name=instance.scenario.name,
        status=status,
        feasible=answer is not None,
        fleet_size=answer_trial.fleet_size if answer_trial else None,
        fleet_size_proven_minimal=minimal,
        fleet_size_lower_bound=lower_bound,
        optimal=status == "optimal",
        total_fleet_size=instance.fleet_available,
        profile=instance.profile,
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
        start=_cell_point(instance, instance.start),
        exploration_rate=instance.scenario.exploration_rate,
        target_response_time_s=instance.scenario.target_response_time_s,
        completion_epochs=completion,
        completion_s=instance.time_s(completion) if completion is not None else None,
        completion_lower_bound_epochs=completion_lb,
        explored_cells=explored,
        explored_area_m2=explored * grid.cell_size_m**2,
        explored_fraction=round(explored / free, 6),
        max_explorable_fraction=max_fraction,
        max_explorable_fraction_upper_bound=max_fraction_ub,
        timeline=_timeline(instance, shown),
        robots=_robot_plans(instance, shown) if shown else [],
        trials=trials,
        message=message,
        time_limit_reached=time_limit_reached,
        wall_time_s=round(wall_time_s, 4),
    )
