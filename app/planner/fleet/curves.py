"""Coverage curves (the paper's Figs. 3 and 4): how much of the area a fleet of a given size
explores by each epoch, for trade-off studies.

A curve ignores ERR and TFS: it sends ``fleet_size`` robots of the scenario's one profile (within
its launch limits) and asks the coverage stage (:func:`app.planner.fleet.strategies.best_coverage`)
for the most cells by the last instant, under ``solver.coverage_time_limit_s``. The per-instant
bound is the counting bound of :mod:`app.planner.compile.bounds` at each instant, capped by the
coverage stage's proven bound for the last instant (cells explored never decrease)."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import build_instance
from app.planner.exact.model_size import check_model_size
from app.planner.fleet.search import ProgressCallback, plan_mission
from app.planner.fleet.strategies import best_coverage, coverage_teams
from app.planner.output.assemble import robot_plans
from app.planner.types.curve import CoverageCurve, CurvePoint
from app.planner.types.errors import InvalidScenarioError, PlanningCanceled
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import Plan
from app.planner.types.profiles import EnergyProfile
from app.planner.types.scenario import Fleet, Scenario
from app.planner.types.stopping import StopCallback, Stopper, StopRequested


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
    sized = scenario.model_copy(update={"fleet": scenario.fleet.model_copy(update={"available": fleet_size})})
    instance = build_instance(sized, profiles=profiles, limits=limits)
    if sized.solver.formulation == "paper":
        check_model_size(instance, limits)
    bound = exploration_bound(instance)
    stop = Stopper(should_stop, deadline)
    try:
        stop.check()
        best, upper = best_coverage(instance, bound, limits, stop)
    except StopRequested:
        raise PlanningCanceled("the coverage curve was canceled", trials=[]) from None
    teams = coverage_teams(instance, bound)
    caps = [0] * instance.instants
    for team in teams:  # the most cells of any fleet that fills the launch points
        caps = [max(a, b) for a, b in zip(caps, bound.explored_upper_bounds(team), strict=True)]
    found = best.replay.explored_by_instant if best is not None else [0] * instance.instants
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
    return plan.model_copy(update={"curves": curves})
