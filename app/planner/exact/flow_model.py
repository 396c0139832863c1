"""The aggregated time-expanded arc-flow relaxation of RP(T, R, kappa).

Identical robots that start together need no names: z[t,c,c'] counts the robots moving from c at
instant t to c' at t+1 (integer), e[t,c] and d[t] are as in the paper. Robot flow conservation
replaces eqs. 2-3, eqs. 4-7 and 9 are kept with sum_r l[r,t,c] = inflow(t,c); the battery of
eq. 8 is kept only in aggregate (total energy of the fleet, and each robot's exploring-move cap).
The families shared with the per-robot model (e, eqs. 1, 4, 5, 7, 9, the exploration-count cut)
are in :mod:`app.planner.exact.constraints`, written once for both; the aggregate ones are here,
in the order :func:`build_flow_model` adds them.

It is a relaxation: every plan of RP gives a flow with the same objective, so "infeasible" and
its optimum are valid for RP. An integer flow of R units in a time-expanded network splits into
R robot paths (:func:`decompose`); when no path of the horizon can empty a battery (see
:func:`energy_cannot_bind`), those paths are a plan of RP, so the relaxation is exact. Without
robot indices there is no symmetry to break, and the model is R times smaller.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pyomo.environ as pyo

from app.planner.compile.bounds import ExplorationBound
from app.planner.compile.energy import EnergyModel
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import explored_sets
from app.planner.exact.constraints import (
    Arrivals,
    Objective,
    add_exploration_count_cut,
    add_exploration_variables,
    add_explored_monotone,
    add_explored_upper,
    add_objective,
    explored,
    polled_terms,
    sensed_by_instant,
)
from app.planner.types.errors import PlannerError, SolverFailure
from app.planner.types.stopping import Stopper, polled


def energy_cannot_bind(instance: Instance, energy: EnergyModel, battery_j: float) -> bool:
    """True when even the dearest transition on every epoch keeps a robot of this energy model,
    starting with ``battery_j``, at >= 0 at t_N."""
    e, battery = energy, battery_j
    n = instance.instants
    dearest = e.fixed_j + e.move_diagonal_j + max(e.explore_j)
    return dearest * (n - 1) <= battery * (1 - 1e-12)


@dataclass(frozen=True)
class FlowIndex:
    robots: int
    instants: int
    start: int
    team: tuple[Robot, ...]
    """R identical robots from one start (the only trials this model plans)."""
    reach: list[list[int]]
    """reach[t]: cells reachable by instant t."""
    arcs: list[tuple[int, int, int]]
    """(t, c, c') with c' = c or a neighbour of c, c reachable by t."""
    out_arcs: dict[tuple[int, int], list[tuple[int, int, int]]]
    in_arcs: dict[tuple[int, int], list[tuple[int, int, int]]]
    stop: Stopper
    """Polled between families and every thousand constraints."""

    @property
    def fixed_start(self) -> int:
        return self.start

    @property
    def explored_before(self) -> frozenset[int]:
        return frozenset()


def _flow_index(instance: Instance, team: tuple[Robot, ...], stop: Stopper) -> FlowIndex:
    n = instance.instants
    grid = instance.grid
    reach = [[c for c, d in enumerate(instance.distance) if 0 <= d <= t] for t in range(n)]
    arcs = [(t, c, j) for t in range(n - 1) for c in reach[t] for j in (c, *grid.neighbours[c])]
    out_arcs: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    in_arcs: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    for a in arcs:
        t, c, j = a
        out_arcs.setdefault((t, c), []).append(a)
        in_arcs.setdefault((t + 1, j), []).append(a)
    return FlowIndex(len(team), n, team[0].starts[0], team, reach, arcs, out_arcs, in_arcs, stop)


def inflow(fx: FlowIndex) -> Arrivals:
    """sum_r l[r,t,c] in aggregate: the robots arriving at (t, c), all R at the start at t_1."""

    def arrivals(m: pyo.ConcreteModel, t: int, c: int) -> Any:
        if t == 0:
            return fx.robots if c == fx.start else 0
        return sum(m.z[a] for a in fx.in_arcs.get((t, c), []))

    return arrivals


def add_arc_flow(m: pyo.ConcreteModel, fx: FlowIndex) -> None:
    """z[t,c,c'] in {0..R}: the robots moving from c at t to c' in {c} U N(c) at t + 1, the sum
    over r of the per-robot model's arc variables x[r,t,c,c'] (eq. 3's moves, eq. 8's motion)."""
    m.ARCS = pyo.Set(dimen=3, initialize=fx.arcs)
    # Sparse, as in the per-robot model: variables are made inside the polled rules.
    m.z = pyo.Var(m.ARCS, domain=pyo.NonNegativeIntegers, bounds=(0, fx.robots), dense=False)


def add_flow_conservation(m: pyo.ConcreteModel, fx: FlowIndex) -> None:
    """Eqs. 2-3 in aggregate: what arrives at (t, c) leaves it along arcs to c or a neighbour,
    sum_{c'} z[t,c,c'] = inflow(t, c), with inflow(0, start) = R. Summed over robots, eq. 2 (one
    place per robot) and the per-robot flow of eq. 3 give exactly this; an integer flow of R
    units splits back into R paths (:func:`decompose`)."""
    arrivals = inflow(fx)
    m.conservation = pyo.Constraint(
        [(t, c) for t in range(fx.instants - 1) for c in fx.reach[t]],
        rule=polled(fx.stop, lambda m, t, c: sum(m.z[a] for a in fx.out_arcs[t, c]) == arrivals(m, t, c)),
    )


def add_explored_by_arrivals(m: pyo.ConcreteModel, fx: FlowIndex) -> None:
    """Eq. 6 in aggregate: R e[t,c] >= inflow(t, c), for t >= 1 (a cell robots are at is explored)."""
    arrivals = inflow(fx)
    m.explored_visit = pyo.Constraint(
        [(t, c) for (t, c) in m.E_INDEX if t > 0],
        rule=polled(fx.stop, lambda m, t, c: fx.robots * m.e[t, c] >= arrivals(m, t, c)),
    )


def add_flow_sensing(m: pyo.ConcreteModel, fx: FlowIndex) -> None:
    """s[t,c] in [0, R]: the robots entering (t, c) while c is unexplored at t - 1, the sum over r
    of the per-robot s[r,t,c] = (1 - e[t-1,c]) l[r,t,c] of eq. 8's sensing and transmission
    term, for t >= 1 and c not the start. Its lower envelope:

        s[t,c] >= inflow(t, c) - R e[t-1,c]

    (all arrivals pay sensing at an unexplored cell; with e[t-1,c] = 1 the right side is <= 0).
    The upper side is :func:`add_sensing_upper`; s <= R (1 - e[t-1,c]) is not written."""
    keys = [(t, c) for (t, c) in m.E_INDEX if t > 0 and c != fx.start]
    m.SENSE = pyo.Set(dimen=2, initialize=keys)
    m.s = pyo.Var(m.SENSE, bounds=(0, fx.robots), dense=False)
    arrivals = inflow(fx)
    m.sensing = pyo.Constraint(
        keys,
        rule=polled(
            fx.stop, lambda m, t, c: m.s[t, c] >= arrivals(m, t, c) - fx.robots * explored(m, t - 1, c)
        ),
    )


def add_explored_paid(m: pyo.ConcreteModel, fx: FlowIndex) -> None:
    """Valid strengthening of eq. 4: e[t,c] <= e[t-1,c] + s[t,c]. A cell newly explored at t was
    entered at t while unexplored, so s[t,c] = inflow(t, c) >= 1 in every plan."""
    # (Tried in the per-robot model too, where it slowed HiGHS's search for a first plan.)
    m.explored_paid = pyo.Constraint(
        list(m.SENSE), rule=polled(fx.stop, lambda m, t, c: m.e[t, c] <= explored(m, t - 1, c) + m.s[t, c])
    )


def add_sensing_upper(m: pyo.ConcreteModel, fx: FlowIndex) -> None:
    """The upper envelope of s: s[t,c] <= inflow(t, c) (only robots there pay its sensing)."""
    arrivals = inflow(fx)
    m.sensing_upper = pyo.Constraint(
        list(m.SENSE), rule=polled(fx.stop, lambda m, t, c: m.s[t, c] <= arrivals(m, t, c))
    )


def add_exploring_cap(m: pyo.ConcreteModel, fx: FlowIndex, bound: ExplorationBound) -> None:
    """Valid cut, the per-robot model's energy cut summed over robots: each robot enters at most
    m = ``bound.exploring_moves_per_robot`` unexplored cells (bounds.py's energy bound), so
    sum_{t,c} s[t,c] <= R m."""
    if not m.SENSE:
        return
    m.exploring_cap = pyo.Constraint(
        expr=sum(m.s[k] for k in m.SENSE) <= fx.robots * bound.exploring_moves(fx.team[0])
    )


def add_fleet_energy(m: pyo.ConcreteModel, fx: FlowIndex, instance: Instance) -> None:
    """Eq. 8 summed over robots and epochs, with b[r,0] = B_max and b[r,t_N] >= 0:

        sum_{t, c != c'} P_move(c,c') dt z[t,c,c'] + sum_{t,c} (P_SEN + P_TX(c)) dt s[t,c]
            <= R (B_max - (P_RX + P_idle) dt (N - 1)).

    The fleet's batteries are pooled, so a solution may run one robot dry (the decomposed paths
    are replayed; :func:`energy_cannot_bind` says when that cannot happen).

    The fixed draw follows the energy horizon (:mod:`app.planner.compile.horizon`): every robot
    pays it on the N - 1 transitions ("trt"), on the transitions while d_t = 1 ("completion",
    with eq. 7's d; the "coverage" objective never meets the target, so on all), or at least on
    every transition with a move ("last_move": moves cost fixed + motion, from R B_max). The
    last is a relaxation of the per-robot charge, as the pooling is."""
    if not m.SENSE:
        return
    energy, grid = instance.kinds[fx.team[0].kind].energy, instance.grid
    battery_j = fx.team[0].battery_j
    horizon = instance.energy_horizon
    per_move = energy.fixed_j if horizon == "last_move" else 0.0
    fx.stop.check()
    motion = sum(
        polled_terms(
            fx.stop,
            ((energy.move_j(grid, c, j) + per_move) * m.z[t, c, j] for (t, c, j) in fx.arcs if c != j),
        )
    )
    sensing = sum(polled_terms(fx.stop, (energy.explore_j[c] * m.s[t, c] for (t, c) in m.SENSE)))
    if horizon == "trt":
        m.fleet_energy = pyo.Constraint(
            expr=motion + sensing <= fx.robots * (battery_j - energy.fixed_j * (fx.instants - 1))
        )
        return
    fixed: object = 0.0  # "last_move": paid with each move, above
    if horizon == "completion":
        charged = sum(m.d[t] for t in range(fx.instants - 1)) if hasattr(m, "d") else fx.instants - 1
        fixed = fx.robots * energy.fixed_j * charged
    m.fleet_energy = pyo.Constraint(expr=motion + sensing + fixed <= fx.robots * battery_j)


def add_frontier(m: pyo.ConcreteModel, fx: FlowIndex, bound: ExplorationBound) -> None:
    """Valid cut, the counting bound E(t) of bounds.py (reach, time, energy and transit, proved
    there): sum_c e[t,c] <= E(t) for every instant t."""
    upper = bound.explored_upper_bounds(fx.team)
    m.frontier = pyo.Constraint(
        range(fx.instants), rule=lambda m, t: sum(m.e[t, c] for c in fx.reach[t]) <= upper[t]
    )


def build_flow_model(
    instance: Instance,
    robots: int | tuple[Robot, ...],
    bound: ExplorationBound,
    objective: Objective = "completion",
    stop: Stopper | None = None,
) -> pyo.ConcreteModel:
    """The aggregated relaxation for ``robots`` robots (a number of the fleet's one kind, or a
    trial's identical robots from one start), family by family; ``stop`` is checked between
    families and inside them (StopRequested, DeadlineReached)."""
    team = instance.robots((robots,)) if isinstance(robots, int) else robots
    if any(r != team[0] for r in team) or len(team[0].starts) != 1:
        raise PlannerError("the flow model plans identical robots from one start")
    stop = stop or Stopper()
    stop.check()
    fx = _flow_index(instance, team, stop)
    m = pyo.ConcreteModel(name=f"RP_flow_R{len(team)}")

    def energy() -> None:
        add_fleet_energy(m, fx, instance)

    families: list[Callable[[], None]] = [
        lambda: add_arc_flow(m, fx),
        lambda: add_flow_conservation(m, fx),
        lambda: add_exploration_variables(m, fx),
        lambda: add_explored_upper(m, fx, inflow(fx)),
        lambda: add_explored_monotone(m, fx),
        lambda: add_explored_by_arrivals(m, fx),
        lambda: add_flow_sensing(m, fx),
        lambda: add_explored_paid(m, fx),
        lambda: add_sensing_upper(m, fx),
        lambda: add_exploration_count_cut(m, fx, sensed_by_instant(m.SENSE, instant_at=0)),
        lambda: add_exploring_cap(m, fx, bound),
        *([energy] if instance.energy_horizon != "completion" else []),
        lambda: add_frontier(m, fx, bound),
        lambda: add_objective(m, fx, bound, instance.required_cells, objective),
    ]
    if instance.energy_horizon == "completion":
        # The fleet's energy charges eq. 7's d_t, which the objective's family declares: last.
        families.append(energy)
    for add in families:
        stop.check()
        add()
    stop.check()
    return m


def decompose(
    m: pyo.ConcreteModel, instance: Instance, robots: int, start: int | None = None
) -> list[list[int]]:
    """Split a solved integer flow into ``robots`` paths (one cell per instant each)."""
    n = instance.instants
    remaining: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for t, c, j in m.ARCS:
        value = m.z[t, c, j].value
        units = round(value) if value is not None else 0
        if units > 0:
            remaining.setdefault((t, c), []).append((j, units))
    first = instance.start if start is None else start
    paths = [[first] for _ in range(robots)]
    for t in range(n - 1):
        for path in paths:
            c = path[-1]
            options = remaining.get((t, c))
            if not options:
                raise SolverFailure(f"the solver's flow does not conserve at instant {t + 1}, cell {c}")
            j, units = options[-1]
            if units == 1:
                options.pop()
            else:
                options[-1] = (j, units - 1)
            path.append(j)
    return paths


def set_flow_start(m: pyo.ConcreteModel, instance: Instance, paths: list[list[int]]) -> None:
    """Give the flow model the values of the plan ``paths`` (a MIP start)."""
    n = instance.instants
    counts: dict[tuple[int, int, int], int] = {}
    for path in paths:
        for t in range(n - 1):
            key = (t, path[t], path[t + 1])
            counts[key] = counts.get(key, 0) + 1
    for key in m.ARCS:
        m.z[key].set_value(counts.get(key, 0))
    explored_at = explored_sets(paths)
    for t, c in m.E_INDEX:
        if not m.e[t, c].fixed:
            m.e[t, c].set_value(1 if c in explored_at[t] else 0)
    for t, c in m.SENSE:
        entering = sum(1 for path in paths if path[t] == c)
        m.s[t, c].set_value(entering if c not in explored_at[t - 1] else 0)
    if hasattr(m, "d"):
        k = instance.required_cells
        for t in range(n):
            if not m.d[t].fixed:
                m.d[t].set_value(1 if len(explored_at[t]) < k else 0)


def flow_model_size(instance: Instance) -> int:
    """Integer variables of the flow model (arcs plus e), robot-count independent."""
    n = instance.instants
    grid = instance.grid
    total = 0
    for c, d in enumerate(instance.distance):
        if 0 <= d < n:
            total += (n - d) * (2 + len(grid.neighbours[c]))
    return total
