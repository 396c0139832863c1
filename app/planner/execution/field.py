"""The link between an execution and the planner: the grid reports are tracked on, the
capacities of the robots it knows, and the field state a replan starts from.

**Replan from the field** (:func:`replan_request`): the state is the robots' latest reports.

- ``elapsed_s`` is the time of the latest report of any robot;
- a robot whose latest report says "lost", has a fatal error, or is older than
  ``silent_after_s`` at that time (or that never reported) is lost;
- every other robot is active at the centre of the free cell it is tracked at, with its
  reported charge;
- the cells explored are those the reports were in or listed.

The request is then an ordinary :class:`ReplanRequest` of the plan followed, and goes through
the replanning of :mod:`app.planner.compile.replan`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from app.planner.compile.grid import Grid, build_grid
from app.planner.execution.ingest import TrackedReport
from app.planner.execution.rules import ExecutionRules
from app.planner.execution.track import Followed
from app.planner.types.errors import InvalidScenarioError
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import Plan
from app.planner.types.replan import ReplanRequest
from app.planner.types.scenario import Scenario


def field_grid(scenario: Scenario, limits: PlannerLimits | None = None) -> Grid:
    """The grid of the mission's area, as the planner built it."""
    return build_grid(scenario, limits or PlannerLimits())


def followed(plan: Plan, scenario: Scenario, grid: Grid) -> Followed:
    return Followed(plan=plan, connectivity=scenario.connectivity, free_cells=grid.free_count)


def capacities_j(plans: Iterable[Plan]) -> dict[int, float]:
    """robot_id -> battery capacity [J] over the plans an execution followed (a robot keeps its
    id across replans; one added by a replan has the next id)."""
    out: dict[int, float] = {}
    for plan in plans:
        profiles = {p.name: p for p in plan.profiles}
        if plan.profile is not None:
            profiles.setdefault(plan.profile.name, plan.profile)
        default = plan.profile or (plan.profiles[0] if plan.profiles else None)
        for robot in plan.robots:
            profile = profiles.get(robot.profile or "", default)
            if profile is not None:
                out[robot.robot_id] = profile.battery_j
    return out


def replan_request(
    plan: Plan,
    grid: Grid,
    latest: Mapping[int, TrackedReport],
    explored: Sequence[tuple[int, int]],
    capacities: Mapping[int, float],
    rules: ExecutionRules,
    *,
    reinforcements: bool = False,
) -> ReplanRequest:
    """The replanning request of ``plan`` from the field state (see the module)."""
    if not latest:
        raise InvalidScenarioError.single(
            ("from_execution",), "no robot has reported yet: there is no field state"
        )
    elapsed = max(r.t_s for r in latest.values())
    first = plan.robots[0].path[0].time_s if plan.robots and plan.robots[0].path else 0.0
    elapsed = max(elapsed, first)
    robots: list[dict[str, object]] = []
    for robot in plan.robots:
        last = latest.get(robot.robot_id)
        gone = last is None or last.state == "lost" or last.fatal or elapsed - last.t_s > rules.silent_after_s
        if gone:
            robots.append({"robot_id": robot.robot_id, "status": "lost"})
            continue
        assert last is not None
        x_m, y_m = grid.centre_m(grid.index[last.cell])
        battery = min(last.battery_j, capacities.get(robot.robot_id, last.battery_j))
        robots.append(
            {"robot_id": robot.robot_id, "status": "active", "x_m": x_m, "y_m": y_m, "battery_j": battery}
        )
    return ReplanRequest.model_validate(
        {
            "elapsed_s": elapsed,
            "robots": robots,
            "explored_cells": [list(c) for c in explored],
            "reinforcements": reinforcements,
        }
    )
