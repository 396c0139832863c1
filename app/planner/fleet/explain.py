"""Explained infeasibility (issue 11): when no fleet within TFS meets ERR within TRT, what would.

- **Shortest TRT.** The fleet (every robot of TFS, within the launch limits: the teams of
  :func:`app.planner.fleet.strategies.coverage_teams`) at horizons of n instants, TRT = n epoch_s.
  Two bounds hold for every horizon and are monotone in n, so they close a window:
  below, no plan explores more than min(L0 + R t, reach(t)) cells by 0-based instant t (time and
  reach), so n is at least the first instant where that reaches K; above, the energy bound with
  neither time nor reach only falls as n grows (more fixed draw), so from the first n where it
  rules K out (found by bisection) no longer TRT does either. A constructive plan over a long
  horizon that meets K at epoch c is a plan of the horizon c + 1 (cut after it: batteries only
  fall). Within the window, each n is decided by the bounds at that horizon and by the fleet
  search's trial: first the horizons after the mission's (how much more time), then the shorter
  ones. Feasibility is not monotone in n (every robot must pay the fixed draw to t_N, so a shorter
  TRT can succeed where a longer one fails), so every n is decided, not bisected; the mission's
  own N is already proven infeasible.
- **Largest ERR within TRT** is the best-effort coverage the plan already gives.
- **Binding resource.** At the mission's horizon, a resource binds (proven) when its bound alone
  rules K out for every team: energy (the fixed draw and the exploring moves the batteries pay
  for), reach (cells within N - 1 moves of a launch point) or time (one new cell per robot per
  epoch). Otherwise time binds, proven, when a plan at a longer TRT meets ERR; energy, proven, when
  no TRT does; and else the resource whose bound is the tightest, not proven.

Its work runs under ``solver.explain_time_limit_s`` (and never past the search's
deadline); what it has not decided by then is reported as a bound.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from app.planner.compile.bounds import ExplorationBound, exploration_bound
from app.planner.compile.energy import battery_tolerance_j
from app.planner.compile.horizon import ends_at_completion
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import Solution
from app.planner.fleet.strategies import coverage_stopper, coverage_teams, default_trial, explored
from app.planner.heuristics.greedy import construct
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import Infeasibility, Resource
from app.planner.types.stopping import DeadlineReached, Stopper

Team = tuple[Robot, ...]


def at_horizon(instance: Instance, instants: int) -> Instance:
    """The same mission with ``instants`` instants (TRT = instants * epoch_s)."""
    trt = float(instants * instance.epoch)
    scenario = instance.scenario.model_copy(update={"target_response_time_s": trt})
    return dataclasses.replace(instance, scenario=scenario, instants=instants)


def _energy_only(bound: ExplorationBound, team: Team) -> int:
    """The energy bound with neither time nor reach: the cells explored at instant 0, plus for
    each robot the most cells whose cheapest entries (a straight move and the cell's sensing and
    transmission) its battery pays for above the fixed draw to t_N. It only falls as the horizon
    grows, the draw with it.

    Under the other energy horizons (:mod:`app.planner.compile.horizon`) a robot pays the fixed
    draw at least on every transition with a move (its k cells take k transitions before tau,
    and before its last move), so each cell costs the fixed draw too, from the whole battery:
    the same at every horizon."""
    instance = bound.instance
    n = instance.instants
    paper = instance.energy_horizon == "trt"
    total = bound.transit_bound(team, 0)
    for robot in team:
        energy = instance.kinds[robot.kind].energy
        owed = energy.fixed_j * (n - 1) if paper else 0.0
        step = energy.move_straight_j + (0.0 if paper else energy.fixed_j)
        budget = robot.battery_j - owed + battery_tolerance_j(energy)
        reachable = (c for c, d in enumerate(instance.distance) if d >= 0)
        costs = sorted(step + energy.explore_j[c] for c in reachable)
        for cost in costs:
            if cost > budget:
                break
            budget -= cost
            total += 1
    return total


def _time_only(bound: ExplorationBound, team: Team) -> int:
    return bound.transit_bound(team, 0) + len(team) * (bound.instance.instants - 1)


@dataclass
class _Horizons:
    """What the search over horizons has decided (numbers of instants)."""

    found: int | None = None
    """The fewest instants with a plan found."""
    lower: int | None = None
    """No horizon below this has a plan (None with ``none_suffices``)."""
    proven: bool = False
    """found == lower, or (none_suffices) every horizon is ruled out."""
    none_suffices: bool = False
    looked_to: int = 0
    """The longest horizon looked at."""


def _first_possible(instance: Instance, robots: int) -> int | None:
    """The time and reach bounds, valid at every horizon: the first number of instants at which
    ``robots`` robots might have explored K cells (None: never, too few cells are reachable)."""
    k = instance.required_cells
    if robots == 0:
        return None
    by_distance: dict[int, int] = {}
    for d in instance.distance:
        if d >= 0:
            by_distance[d] = by_distance.get(d, 0) + 1
    if sum(by_distance.values()) < k:
        return None
    start = min(robots, len(instance.launch))
    reach, t = 0, 0
    while True:
        reach += by_distance.get(t, 0)
        if min(start + robots * t, reach) >= k:
            return t + 1
        t += 1


def _fleet_robots(instance: Instance) -> int:
    capacity = instance.launch_capacity
    total = instance.fleet_available
    return total if capacity is None else min(total, capacity)


def _upper_by_construction(
    instance: Instance, lower: int, cap: int, limits: PlannerLimits, stop: Stopper
) -> int | None:
    """A constructive plan over the longest horizon each kind's battery lasts (at most ``cap``):
    the first epoch at which it meets K gives a horizon with a plan."""
    horizons = set()
    for kind in instance.kinds:
        fixed = kind.energy.fixed_j
        lasts = int(kind.energy.battery_j // fixed) + 1 if fixed > 0 else cap
        horizons.add(min(cap, lasts))
    best: int | None = None
    for n in sorted((h for h in horizons if h >= lower), reverse=True):
        long = at_horizon(instance, n)
        bound = exploration_bound(long)
        for team in coverage_teams(long, bound):
            stop.check()
            built = construct(
                long,
                team,
                seed=long.scenario.solver.seed,
                max_restarts=limits.construct_restarts,
                max_work=limits.construct_work,
                stop=stop,
            )
            plan = Solution.from_paths(long, built.paths, team)
            if plan.replay.explored_by_instant[-1] >= long.required_cells:
                needed = plan.completion_epochs + 1  # the plan cut after its K-th cell
                best = needed if best is None else min(best, needed)
    return best


def _teams(instance: Instance, n: int) -> tuple[Instance, ExplorationBound, list[Team]]:
    inst = at_horizon(instance, n)
    bound = exploration_bound(inst)
    return inst, bound, coverage_teams(inst, bound)


def _energy_allows(instance: Instance, n: int) -> bool:
    """The energy bound (no time, no reach) of some team at ``n`` instants reaches K."""
    inst, bound, teams = _teams(instance, n)
    return any(_energy_only(bound, t) >= inst.required_cells for t in teams)


def _energy_limit(instance: Instance, first: int, cap: int) -> int | None:
    """The fewest instants >= ``first`` at which the energy bound rules K out (it stays ruled out
    after), by bisection; None when it allows K up to ``cap``."""
    if _energy_allows(instance, cap):
        return None
    low, high = first, cap  # the limit is in [low, high]
    while low < high:
        mid = (low + high) // 2
        if _energy_allows(instance, mid):
            low = mid + 1
        else:
            high = mid
    return low


def _shortest_horizon(instance: Instance, limits: PlannerLimits, stop: Stopper) -> _Horizons:
    first = _first_possible(instance, _fleet_robots(instance))
    if first is None:  # too few cells are reachable at all
        return _Horizons(none_suffices=True, proven=True)
    cap = min(limits.max_instants, max(4 * instance.instants, 2 * first))
    if first > cap:
        return _Horizons(lower=first, looked_to=first)
    limit = _energy_limit(instance, first, cap)
    last = cap if limit is None else limit - 1
    if first > last:
        return _Horizons(none_suffices=True, proven=True, looked_to=first)
    n0 = instance.instants
    decided: dict[int, bool] = {n0: False}  # instants -> has a plan (the search proved N infeasible)
    result = _Horizons(looked_to=first)
    try:
        upper = _upper_by_construction(instance, first, last, limits, stop)
        end = last if upper is None else upper - 1
        if upper is not None:
            decided[upper] = True
        if ends_at_completion(instance.energy_horizon):
            # Monotone: a plan of n instants, its robots staying after completion, is a plan of
            # every longer horizon (nothing is drawn after completion). So no shorter TRT than
            # the mission's has one, and the longer ones are bisected.
            decided.update(dict.fromkeys(range(first, n0), False))
            _bisect_horizons(instance, n0, end + 1, decided, result, limits, stop)
            return _summarise(decided, first, last, limit, result)
        longer = range(n0 + 1, end + 1)
        shorter = range(first, min(n0, end + 1))
        for side in (longer, shorter):
            for n in side:
                if n in decided:
                    continue
                stop.check()
                result.looked_to = max(result.looked_to, n)
                verdict = _decide(instance, n, limits, stop)
                if verdict is not None:
                    decided[n] = verdict
                if verdict:
                    break  # the shortest of this side
    except DeadlineReached:
        pass
    return _summarise(decided, first, last, limit, result)


def _bisect_horizons(
    instance: Instance,
    low: int,
    high: int,
    decided: dict[int, bool],
    result: _Horizons,
    limits: PlannerLimits,
    stop: Stopper,
) -> None:
    """Feasibility monotone in n, ``low`` without a plan and ``high`` with one (or past the
    window): bisect for the fewest instants with a plan. An undecided horizon is left open and
    the bisection goes on above it (a plan found there still bounds the answer)."""
    while high - low > 1:
        stop.check()
        mid = (low + high) // 2
        probe, verdict = mid, _decide(instance, mid, limits, stop)
        while verdict is None and probe + 1 < high:
            probe += 1
            verdict = _decide(instance, probe, limits, stop)
        result.looked_to = max(result.looked_to, probe)
        if verdict is None:
            return  # undecided from mid up: what lies above low stays open
        if not verdict:
            decided.update(dict.fromkeys(range(low + 1, probe + 1), False))
            low = probe
            continue
        decided[probe] = True
        if probe != mid:
            return  # mid .. probe - 1 undecided: open, below the plan found
        high = mid


def _summarise(
    decided: dict[int, bool], first: int, last: int, limit: int | None, result: _Horizons
) -> _Horizons:
    plans = [n for n, ok in decided.items() if ok]
    result.found = min(plans) if plans else None
    open_ = [n for n in range(first, last + 1) if decided.get(n) is not False]
    result.looked_to = max([result.looked_to, *decided])
    if not open_:
        # Every horizon of the window is ruled out, and the energy bound rules out the rest.
        result.none_suffices = result.proven = limit is not None
        result.lower = None if limit is not None else last + 1
        return result
    result.lower = open_[0]
    result.proven = result.found is not None and result.found == result.lower
    return result


def _decide(instance: Instance, n: int, limits: PlannerLimits, stop: Stopper) -> bool | None:
    """Whether the fleet has a plan at ``n`` instants: True, False (proven), None (undecided)."""
    inst, bound, teams = _teams(instance, n)
    k = inst.required_cells
    if not teams or max(bound.max_explored(t, n - 1) for t in teams) < k:
        return False
    undecided = False
    for team in teams:
        trial, plan = default_trial(inst, team, bound, limits, stop)
        if plan is not None:
            return True
        undecided = undecided or trial.outcome not in ("infeasible", "infeasible_by_bound")
    return None if undecided else False


def _binding(
    instance: Instance, bound: ExplorationBound, teams: list[Team], horizons: _Horizons
) -> tuple[Resource, bool, str]:
    n, k = instance.instants, instance.required_cells
    if not teams:
        return (
            "energy",
            True,
            (f"the fixed draw empties every battery before the last instant ({n - 1} epochs)"),
        )
    energy = max(_energy_only(bound, t) for t in teams)
    reach = max(bound.reach(t, n - 1) for t in teams)
    time = max(_time_only(bound, t) for t in teams)
    if energy < k:
        return "energy", True, f"the batteries pay for at most {energy} explored cells, {k} required"
    if reach < k:
        start = "the start" if len(instance.launch) == 1 else "a launch point"
        where = f"within {n - 1} moves of {start}"
        return "reach", True, f"only {reach} cells are {where}, {k} required"
    if time < k:
        return "time", True, f"one new cell per robot per epoch: at most {time} cells by TRT, {k} required"
    if horizons.found is not None and horizons.found > n:
        trt = float(horizons.found * instance.epoch)
        return "time", True, f"a plan with TRT {trt:g} s meets ERR with the same fleet"
    if horizons.none_suffices:
        return "energy", True, "no TRT, however long, meets ERR: the batteries run out first"
    together = "not isolated: the batteries and the time bind together"
    if energy <= time:
        return "energy", False, f"{together}; the energy bound ({energy} cells) is the tighter"
    return "time", False, f"{together}; the time bound ({time} cells) is the tighter"


def explain_infeasibility(
    instance: Instance,
    bound: ExplorationBound,
    limits: PlannerLimits,
    stop: Stopper,
    best_effort: Solution | None,
    coverage_upper_bound: int,
) -> Infeasibility:
    """What would meet the target, for a mission that no fleet within TFS can do (see the module)."""
    own = coverage_stopper(stop, instance.scenario.solver.explain_time_limit_s)
    horizons = _shortest_horizon(instance, limits, own)
    stop.deadline_passed()
    resource, proven, reason = _binding(instance, bound, coverage_teams(instance, bound), horizons)
    epoch = instance.epoch
    free = instance.grid.free_count
    cells = explored(best_effort)
    found = horizons.found
    proven_none = horizons.none_suffices
    return Infeasibility(
        binding_resource=resource,
        binding_resource_proven=proven,
        binding_reason=reason,
        shortest_trt_s=float(found * epoch) if found is not None else None,
        shortest_trt_lower_bound_s=float(horizons.lower * epoch) if horizons.lower is not None else None,
        shortest_trt_proven=horizons.proven,
        shortest_trt_completion_s=float((found - 1) * epoch) if found is not None else None,
        no_trt_suffices=proven_none,
        largest_err=round(cells / free, 6),
        largest_err_upper_bound=round(coverage_upper_bound / free, 6),
        largest_err_proven=cells == coverage_upper_bound,
        trt_search_limit_s=float(horizons.looked_to * epoch) if found is None and not proven_none else None,
    )
