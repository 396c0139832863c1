"""Compile a replan: the parent mission's scenario and plan, and the state the field reports.

Conventions (README "Replanning"):

- The parent's instants are t_i = (i - 1) epoch_s, i = 1..N; its horizon is H = (N - 1) epoch_s.
  A replan at ``elapsed_s`` = E (0 <= E <= H, exact) has the instants E + j epoch_s <= H,
  j = 0..N' - 1, so N' = floor((H - E) / epoch_s) + 1: at E = 0 the parent's N.
- The target is the parent's K cells by the last instant, cells explored so far counting: the
  reported ``explored_cells`` (or, ``"as_planned"``, the cells the parent plan explored by its last
  instant at or before E) and the cells of the active robots.
- Active robots continue from the cell of their reported position with their reported battery
  (at most their profile's capacity) and keep their ``robot_id``. Lost robots are gone. An active
  robot whose battery cannot pay the fixed draw of the N' - 1 remaining transitions is planned as
  lost (the plan says so); its reported cell counts as explored.
- With ``reinforcements``, robots of the unused fleet (each entry's ``available`` less the robots
  of that profile in the parent plan, lost ones included) may be sent from the launch points (or
  the start), full battery, within ``max_robots``; they get new ids after every robot deployed
  so far (ids run 1, 2, ... in the order robots were deployed).
- The replan is compiled from its parent's scenario as it is, ``start_time`` (the parent's
  deployment) included: its instants are times since that deployment, so the absolute times of
  its plan (start_time + time_s) are right as they are.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

from app.planner.compile.energy import battery_tolerance_j
from app.planner.compile.grid import point_cell
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.robots import Robot
from app.planner.types.errors import FieldIssue, InvalidScenarioError
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import Plan
from app.planner.types.profiles import EnergyProfile
from app.planner.types.replan import ReplanRequest
from app.planner.types.scenario import Scenario
from app.planner.types.timebase import exact


@dataclass(frozen=True)
class Replan:
    """A compiled replan: the instance to plan and what the field report said."""

    instance: Instance
    elapsed_s: float
    continuing: tuple[int, ...]
    """Ids of the robots that continue (active, and able to last the horizon)."""
    lost: tuple[int, ...]
    """Ids reported lost."""
    cannot_last: tuple[int, ...]
    """Ids reported active whose battery cannot last the remaining horizon (planned as lost)."""
    explored_before: int
    """Cells explored at the replan's first instant, before any robot moves."""
    deployed: dict[str, int]
    """Robots of each profile deployed before this replan (lost ones included)."""


def deployed_so_far(instance: Instance, parent: Plan) -> list[int]:
    """Robots of each kind deployed up to the parent plan: the parent's, or for a replan its
    record of all deployed so far (robots lost earlier are in no later plan)."""
    if parent.replan is not None and parent.replan.deployed:
        return [parent.replan.deployed.get(kind.name, 0) for kind in instance.kinds]
    return [
        sum(1 for r in parent.robots if _kind_of(instance, parent, r.robot_id) == i)
        for i in range(len(instance.kinds))
    ]


def replan_instants(instance: Instance, elapsed_s: float) -> int:
    """N' = floor((H - E) / epoch_s) + 1 (exact); InvalidScenarioError when E is after H."""
    epoch = instance.epoch
    horizon = (instance.instants - 1) * epoch
    elapsed = exact(elapsed_s)
    if elapsed > horizon:
        raise InvalidScenarioError.single(
            ("elapsed_s",),
            f"{elapsed_s:g} s is after the last instant of the plan ({float(horizon):g} s)",
        )
    return math.floor((horizon - elapsed) / epoch) + 1


def _kind_of(instance: Instance, parent: Plan, robot_id: int) -> int:
    robot = next(r for r in parent.robots if r.robot_id == robot_id)
    if robot.profile is None:
        return 0
    return next(i for i, kind in enumerate(instance.kinds) if kind.name == robot.profile)


def _origin(parent: Plan) -> float:
    """When the parent plan's first instant is (a replan's elapsed_s, else 0)."""
    return parent.replan.elapsed_s if parent.replan is not None else 0.0


def _explored_as_planned(instance: Instance, parent: Plan, elapsed_s: float) -> set[int]:
    """Cells the parent plan explored by its last instant at or before ``elapsed_s``."""
    last = math.floor((exact(elapsed_s) - exact(_origin(parent))) / instance.epoch)
    index = instance.grid.index
    cells: set[int] = set()
    for robot in parent.robots:
        for point in robot.path[: last + 1]:
            cells.add(index[(point.col, point.row)])
    return cells


def build_replan(
    scenario: Scenario,
    parent: Plan,
    request: ReplanRequest,
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
) -> Replan:
    """The instance of the rest of the parent's horizon from the reported state (raises
    InvalidScenarioError naming the request's field for what the parent rules out)."""
    if not parent.robots:
        raise InvalidScenarioError.single(("robots",), "the parent mission has no plan with robots to replan")
    base = build_instance(scenario, profiles=profiles, limits=limits)
    n = replan_instants(base, request.elapsed_s)
    if exact(request.elapsed_s) < exact(_origin(parent)):
        raise InvalidScenarioError.single(
            ("elapsed_s",),
            f"{request.elapsed_s:g} s is before the first instant of the plan ({_origin(parent):g} s)",
        )
    grid = base.grid
    planned = {r.robot_id for r in parent.robots}
    issues: list[FieldIssue] = []
    reported = {r.robot_id for r in request.robots}
    for missing in sorted(planned - reported):
        issues.append(
            FieldIssue(("robots",), f"robot {missing} of the plan is not reported: give it as active or lost")
        )
    field: list[Robot] = []
    seen_by_lost: set[int] = set()
    lost: list[int] = []
    cannot_last: list[int] = []
    for i, report in enumerate(request.robots):
        if report.robot_id not in planned:
            known = ", ".join(str(r) for r in sorted(planned))
            issues.append(
                FieldIssue(
                    ("robots", i, "robot_id"), f"no robot {report.robot_id} in the plan (robots {known})"
                )
            )
            continue
        if report.status == "lost":
            lost.append(report.robot_id)
            continue
        kind = _kind_of(base, parent, report.robot_id)
        energy = base.kinds[kind].energy
        battery = report.battery_j
        assert battery is not None  # the request's validator
        if battery > energy.battery_j:
            issues.append(
                FieldIssue(
                    ("robots", i, "battery_j"),
                    f"{battery:g} J is above the capacity {energy.battery_j:g} J of profile "
                    f"{base.kinds[kind].name!r}",
                )
            )
            continue
        try:
            cell = point_cell(grid, scenario, report, ("robots", i))
        except InvalidScenarioError as exc:
            issues.extend(exc.issues)
            continue
        # A robot that cannot pay the fixed draw to t_N is in no plan under "trt", nor under
        # "completion" (it would oblige the mission to end before its battery does); under
        # "last_move" it is powered down after its last move, at no cost.
        lasts = base.energy_horizon == "last_move" or (
            battery >= energy.fixed_j * (n - 1) - battery_tolerance_j(energy)
        )
        if not lasts:
            cannot_last.append(report.robot_id)
            seen_by_lost.add(cell)  # it was there: its cell is explored
            continue
        field.append(Robot(kind, (cell,), battery, robot_id=report.robot_id))
    explored: set[int] = set()
    if request.explored_cells == "as_planned":
        explored = _explored_as_planned(base, parent, request.elapsed_s)
    else:
        for j, (col, row) in enumerate(request.explored_cells):
            cell_index = grid.index.get((col, row))
            if cell_index is None:
                issues.append(
                    FieldIssue(("explored_cells", j), f"[{col}, {row}] is not a free cell of the area")
                )
            else:
                explored.add(cell_index)
    if issues:
        raise InvalidScenarioError(issues)
    explored |= seen_by_lost
    deployed = deployed_so_far(base, parent)
    kinds = tuple(
        dataclasses.replace(
            kind, available=max(0, kind.available - deployed[i]) if request.reinforcements else 0
        )
        for i, kind in enumerate(base.kinds)
    )
    sources = {c for r in field for c in r.starts}
    if any(k.available for k in kinds):
        sources |= {p.cell for p in base.launch}
    robot_cells = {c for r in field for c in r.starts}
    instance = dataclasses.replace(
        base,
        kinds=kinds,
        instants=n,
        field=tuple(field),
        explored_at_start=frozenset(explored - robot_cells),
        time_offset=exact(request.elapsed_s),
        distance=grid.distances_from(*sorted(sources)) if sources else [-1] * grid.free_count,
        # Ids run 1, 2, ... in the order robots were deployed (the mission's, then each replan's
        # added ones): the next is after every robot deployed so far, lost ones included.
        first_robot_id=sum(deployed) + 1,
        replanning=True,
    )
    return Replan(
        instance=instance,
        deployed={kind.name: deployed[i] for i, kind in enumerate(base.kinds)},
        elapsed_s=request.elapsed_s,
        continuing=tuple(r.robot_id for r in field if r.robot_id is not None),
        lost=tuple(lost),
        cannot_last=tuple(cannot_last),
        explored_before=len(explored | robot_cells),
    )
