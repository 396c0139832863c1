"""Coverage curves (the paper's Figs. 3 and 4): how much of the area a fleet of a given size
explores by each epoch, for trade-off studies.

A curve ignores ERR and TFS: it sends ``fleet_size`` robots of the scenario's one profile (within
its launch limits) and asks the coverage stage (:func:`app.planner.fleet.strategies.best_coverage`)
for the most cells by the last instant, under ``solver.coverage_time_limit_s`` (ERR plays no part:
the curve's target is every cell). Each instant's count is the most of the plans found there: the
coverage stage's, which maximises the last instant, and the constructive plan, which explores as
early as it can; ``robots`` are the former's paths. What the exact stage adds within its time
limit depends on the machine; the constructive part does not. The per-instant
bound is the counting bound of :mod:`app.planner.compile.bounds` at each instant, capped by the
coverage stage's proven bound for the last instant (cells explored never decrease)."""

from __future__ import annotations

import itertools
import time
from collections.abc import Mapping, Sequence

from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import Solution
from app.planner.exact.model_size import check_model_size
from app.planner.fleet.search import ProgressCallback, plan_mission
from app.planner.fleet.strategies import best_coverage, coverage_teams
from app.planner.heuristics.greedy import construct
from app.planner.output.assemble import robot_plans
from app.planner.types.curve import CoverageCurve, CurvePoint
from app.planner.types.errors import InvalidScenarioError, PlanningCanceled
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import Plan
from app.planner.types.profiles import EnergyProfile
from app.planner.types.scenario import Fleet, Scenario
from app.planner.types.stopping import StopCallback, Stopper, StopRequested, work_deadline


def coverage_curve(
    scenario: Scenario,
    fleet_size: int,
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
    should_stop: StopCallback | None = None,
    deadline: float | None = None,
) -> CoverageCurve:
    """The most cells ``fleet_size`` robots of the scenario's profile explore by each instant.

    Raises InvalidScenarioError naming ``fleet`` for a mixed fleet (a curve is one profile's) and
    PlanningCanceled when ``should_stop`` asks; past ``deadline`` (``time.monotonic()``) the curve
    is what was found, with ``time_limit_reached``."""
    started = time.perf_counter()
    if not isinstance(scenario.fleet, Fleet):
        raise InvalidScenarioError.single(
            ("fleet",), "a coverage curve is one profile's: give fleet.profile, not fleet.mix"
        )
    limits = limits or PlannerLimits()
    # ERR 1: the constructive plan's target is every cell, so it does not stop at the mission's K.
    fleet = scenario.fleet.model_copy(update={"available": fleet_size})
    sized = scenario.model_copy(update={"fleet": fleet, "exploration_rate": 1.0})
    instance = build_instance(sized, profiles=profiles, limits=limits)
    if sized.solver.formulation == "paper":
        check_model_size(instance, limits)
    bound = exploration_bound(instance)
    stop = Stopper(should_stop, work_deadline(deadline))
    try:
        stop.check()
        best, upper = best_coverage(instance, bound, limits, stop)
        teams = coverage_teams(instance, bound)
        early = [_constructed(instance, team, limits, stop) for team in teams]
    except StopRequested:
        raise PlanningCanceled("the coverage curve was canceled", trials=[]) from None
    caps = [0] * instance.instants
    found = [0] * instance.instants
    for team in teams:  # the most cells of any fleet that fills the launch points
        caps = [max(a, b) for a, b in zip(caps, bound.explored_upper_bounds(team), strict=True)]
    for plan in [best, *early]:
        if plan is not None:
            found = [max(a, b) for a, b in zip(found, plan.replay.explored_by_instant, strict=True)]
    free = instance.grid.free_count
    points = []
    for t, (cells, cap) in enumerate(zip(found, caps, strict=True)):
        ub = max(cells, min(cap, upper))
        points.append(
            CurvePoint(
                instant=t + 1,
                time_s=instance.time_s(t),
                explored_cells=cells,
                explored_fraction=round(cells / free, 6),
                upper_bound_cells=ub,
                upper_bound_fraction=round(ub / free, 6),
            )
        )
    proven = all(p.explored_cells == p.upper_bound_cells for p in points)
    sent = len(best.paths) if best is not None else 0
    last = points[-1]
    how = "proven the most at every instant" if proven else f"at most {last.upper_bound_cells} is proven"
    message = (
        f"{sent} robot(s) explore {last.explored_cells} of {free} cells ({last.explored_fraction:.1%}) "
        f"by {last.time_s:g} s; {how}."
    )
    if sent < fleet_size:
        message += (
            f" {fleet_size - sent} of the {fleet_size} robots are not sent: the launch points take "
            "fewer, or their battery cannot last the horizon."
        )
    return CoverageCurve(
        fleet_size=fleet_size,
        profile=instance.kinds[0].name,
        proven=proven,
        points=points,
        robots=robot_plans(instance, best) if best is not None else [],
        message=message,
        time_limit_reached=stop.reached,
        wall_time_s=round(time.perf_counter() - started, 4),
    )


def _constructed(
    instance: Instance, team: tuple[Robot, ...], limits: PlannerLimits, stop: Stopper
) -> Solution:
    """The constructive plan of ``team``: it explores as early as it can (the coverage stage's
    exact plans maximise the last instant only, and may idle first)."""
    built = construct(
        instance,
        team,
        seed=instance.scenario.solver.seed,
        max_restarts=limits.construct_restarts,
        max_work=limits.construct_work,
        stop=stop,
    )
    return Solution.from_paths(instance, built.paths, team)


def plan_with_curves(
    scenario: Scenario,
    curve_fleet_sizes: Sequence[int],
    *,
    profiles: Mapping[str, EnergyProfile] | None = None,
    limits: PlannerLimits | None = None,
    on_progress: ProgressCallback | None = None,
    should_stop: StopCallback | None = None,
    deadline: float | None = None,
) -> Plan:
    """:func:`plan_mission`, then one :func:`coverage_curve` per fleet size (a study's point):
    the plan carries them in ``curves``, in the order given."""
    plan = plan_mission(
        scenario,
        profiles=profiles,
        limits=limits,
        on_progress=on_progress,
        should_stop=should_stop,
        deadline=deadline,
    )
    curves = [
        coverage_curve(
            scenario, size, profiles=profiles, limits=limits, should_stop=should_stop, deadline=deadline
        )
        for size in curve_fleet_sizes
    ]
    return plan.model_copy(update={"curves": no_fewer_with_more(curves)})


def no_fewer_with_more(curves: list[CoverageCurve]) -> list[CoverageCurve]:
    """More robots explore no fewer cells: where a curve sends at least as many robots as a
    smaller fleet's and has fewer cells at an instant, that fleet's plan (the extra robots staying
    at their start, which their battery pays for like the others') gives its count there."""
    out = list(curves)
    order = sorted(range(len(out)), key=lambda i: out[i].fleet_size)
    for a, b in itertools.pairwise(order):
        small, large = out[a], out[b]
        if len(large.robots) < len(small.robots):
            continue
        points = [
            q if q.explored_cells >= p.explored_cells else q.model_copy(update=_raised(q, p))
            for p, q in zip(small.points, large.points, strict=True)
        ]
        if points != large.points:
            proven = all(p.explored_cells == p.upper_bound_cells for p in points)
            message = large.message + (
                f" At some instants the count is the plan of {small.fleet_size} robot(s) (more robots "
                "explore no fewer cells)."
            )
            out[b] = large.model_copy(update={"points": points, "proven": proven, "message": message})
    return out


def _raised(point: CurvePoint, by: CurvePoint) -> dict[str, object]:
    cells = by.explored_cells
    bound = max(point.upper_bound_cells, cells)
    return {
        "explored_cells": cells,
        "explored_fraction": by.explored_fraction,
        "upper_bound_cells": bound,
        "upper_bound_fraction": max(point.upper_bound_fraction, by.explored_fraction),
    }
