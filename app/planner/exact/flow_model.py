"""The aggregated time-expanded arc-flow relaxation of RP(T, R, kappa).

Identical robots that start together need no names: z[t,c,c'] counts the robots moving from c at
instant t to c' at t+1 (integer), e[t,c] and d[t] are as in the paper. Robot flow conservation
replaces eqs. 2-3, eqs. 4-7 and 9 are kept with sum_r l[r,t,c] = inflow(t,c); the battery of
eq. 8 is kept only in aggregate (total energy of the fleet, and each robot's exploring-move cap).

It is a relaxation: every plan of RP gives a flow with the same objective, so "infeasible" and
its optimum are valid for RP. An integer flow of R units in a time-expanded network splits into
R robot paths (:func:`decompose`); when no path of the horizon can empty a battery (see
:func:`energy_cannot_bind`), those paths are a plan of RP, so the relaxation is exact. Without
robot indices there is no symmetry to break, and the model is R times smaller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pyomo.environ as pyo

from app.planner.compile.bounds import ExplorationBound
from app.planner.compile.instance import Instance
from app.planner.compile.solution import explored_sets
from app.planner.exact.robot_model import Objective, add_objective
from app.planner.types.errors import SolverFailure
from app.planner.types.stopping import Stopper, polled


def energy_cannot_bind(instance: Instance) -> bool:
    """True when even the dearest transition on every epoch keeps the battery >= 0 at t_N."""
    e = instance.energy
    n = instance.instants
    dearest = e.fixed_j + e.move_diagonal_j + max(e.explore_j)
    return dearest * (n - 1) <= e.battery_j * (1 - 1e-12)


@dataclass(frozen=True)
class FlowIndex:
    robots: int
    instants: int
    start: int
    reach: list[list[int]]
    """reach[t]: cells reachable by instant t."""
    arcs: list[tuple[int, int, int]]
    """(t, c, c') with c' = c or a neighbour of c, c reachable by t."""
    out_arcs: dict[tuple[int, int], list[tuple[int, int, int]]]
    in_arcs: dict[tuple[int, int], list[tuple[int, int, int]]]
    stop: Stopper
    """Polled between families and every thousand constraints."""


def _flow_index(instance: Instance, robots: int, stop: Stopper) -> FlowIndex:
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
    return FlowIndex(robots, n, instance.start, reach, arcs, out_arcs, in_arcs, stop)


def _inflow(m: pyo.ConcreteModel, fx: FlowIndex, t: int, c: int) -> Any:
    """sum_r l[r,t,c] in aggregate: the robots arriving at (t, c)."""
    if t == 0:
        return fx.robots if c == fx.start else 0
    return sum(m.z[a] for a in fx.in_arcs.get((t, c), []))


def _e_prev(m: pyo.ConcreteModel, t: int, c: int) -> Any:
    return m.e[t - 1, c] if (t - 1, c) in m.E else 0


def add_arc_flow(m: pyo.ConcreteModel, fx: FlowIndex) -> None:
    """Eqs. 2-3 in aggregate: z[t,c,c'] robots move along each arc, and what arrives at (t, c)
    leaves it."""
    m.ARCS = pyo.Set(dimen=3, initialize=fx.arcs)
    # Sparse, as in model.py: variables are made inside the polled rules.
    m.z = pyo.Var(m.ARCS, domain=pyo.NonNegativeIntegers, bounds=(0, fx.robots), dense=False)
    fx.stop.check()
    m.conservation = pyo.Constraint(
        [(t, c) for t in range(fx.instants - 1) for c in fx.reach[t]],
        rule=polled(fx.stop, lambda m, t, c: sum(m.z[a] for a in fx.out_arcs[t, c]) == _inflow(m, fx, t, c)),
    )


def add_flow_exploration(m: pyo.ConcreteModel, fx: FlowIndex) -> None:
    """Eqs. 4-6 with sum_r l[r,t,c] = inflow(t, c); eq. 6 as R e[t,c] >= inflow(t, c)."""
    m.E = pyo.Set(dimen=2, initialize=[(t, c) for t in range(fx.instants) for c in fx.reach[t]])
    m.e = pyo.Var(m.E, domain=pyo.Binary, dense=False)
    m.e[0, fx.start].fix(1)
    rest = [(t, c) for (t, c) in m.E if t > 0]
    m.explored_upper = pyo.Constraint(
        rest, rule=polled(fx.stop, lambda m, t, c: m.e[t, c] <= _e_prev(m, t, c) + _inflow(m, fx, t, c))
    )
    m.explored_monotone = pyo.Constraint(
        [(t, c) for (t, c) in rest if (t - 1, c) in m.E],
        rule=polled(fx.stop, lambda m, t, c: m.e[t, c] >= m.e[t - 1, c]),
    )
    m.explored_visit = pyo.Constraint(
        rest, rule=polled(fx.stop, lambda m, t, c: fx.robots * m.e[t, c] >= _inflow(m, fx, t, c))
    )


def add_flow_sensing(m: pyo.ConcreteModel, fx: FlowIndex) -> list[tuple[int, int]]:
    """Sensing entries s[t,c]: robots entering (t, c) while c is unexplored at t - 1 (eq. 8's
    product), and c becomes explored at t only if robots paid sensing there:
    e[t,c] <= e[t-1,c] + s[t,c]. Returns the (t, c) keys of s."""
    keys = [(t, c) for (t, c) in m.E if t > 0 and c != fx.start]
    m.SENSE = pyo.Set(dimen=2, initialize=keys)
    m.s = pyo.Var(m.SENSE, bounds=(0, fx.robots), dense=False)
    m.sensing = pyo.Constraint(
        keys,
        rule=polled(
            fx.stop, lambda m, t, c: m.s[t, c] >= _inflow(m, fx, t, c) - fx.robots * _e_prev(m, t, c)
        ),
    )
    # (Tried in the per-robot model too, where it slowed HiGHS's search for a first plan.)
    m.explored_paid = pyo.Constraint(
        keys, rule=polled(fx.stop, lambda m, t, c: m.e[t, c] <= _e_prev(m, t, c) + m.s[t, c])
    )
    m.sensing_upper = pyo.Constraint(
        keys, rule=polled(fx.stop, lambda m, t, c: m.s[t, c] <= _inflow(m, fx, t, c))
    )
    return keys


def add_flow_cuts(
    m: pyo.ConcreteModel,
    fx: FlowIndex,
    instance: Instance,
    bound: ExplorationBound,
    sense_keys: list[tuple[int, int]],
) -> None:
    """Valid aggregate cuts: explored cells come from sensing entries; each robot's exploring
    moves are capped by its battery (bounds.py); the fleet's energy (eq. 8 summed over robots);
    the frontier bound E(t) on explored cells."""
    energy, grid, n = instance.energy, instance.grid, fx.instants
    by_t: dict[int, list[tuple[int, int]]] = {}
    for key in sense_keys:
        by_t.setdefault(key[0], []).append(key)
    if sense_keys:
        m.exploration_count = pyo.Constraint(
            range(1, n),
            rule=polled(
                fx.stop,
                lambda m, t: (
                    sum(m.e[t, c] for c in fx.reach[t])
                    <= 1 + sum(m.s[k] for tt in range(1, t + 1) for k in by_t.get(tt, []))
                ),
                every=10,
            ),
        )
        m.exploring_cap = pyo.Constraint(
            expr=sum(m.s[k] for k in sense_keys) <= fx.robots * bound.exploring_moves_per_robot
        )
        fx.stop.check()
        motion = sum(energy.move_j(grid, c, j) * m.z[t, c, j] for (t, c, j) in fx.arcs if c != j)
        sensing = sum(energy.explore_j[c] * m.s[t, c] for (t, c) in sense_keys)
        m.fleet_energy = pyo.Constraint(
            expr=motion + sensing <= fx.robots * (energy.battery_j - energy.fixed_j * (n - 1))
        )
    upper = bound.explored_upper_bounds(fx.robots)
    m.frontier = pyo.Constraint(range(n), rule=lambda m, t: sum(m.e[t, c] for c in fx.reach[t]) <= upper[t])


def build_flow_model(
    instance: Instance,
    robots: int,
    bound: ExplorationBound,
    objective: Objective = "completion",
    stop: Stopper | None = None,
) -> pyo.ConcreteModel:
    """The aggregated relaxation for ``robots`` robots, family by family; ``stop`` is checked
    between families and inside them (StopRequested, DeadlineReached)."""
    stop = stop or Stopper()
    stop.check()
    fx = _flow_index(instance, robots, stop)
    m = pyo.ConcreteModel(name=f"RP_flow_R{robots}")
    stop.check()
    add_arc_flow(m, fx)
    stop.check()
    add_flow_exploration(m, fx)
    stop.check()
    sense_keys = add_flow_sensing(m, fx)
    stop.check()
    add_flow_cuts(m, fx, instance, bound, sense_keys)
    stop.check()
    add_objective(m, fx, bound, instance.required_cells, objective)
    return m


def decompose(m: pyo.ConcreteModel, instance: Instance, robots: int) -> list[list[int]]:
    """Split a solved integer flow into ``robots`` paths (one cell per instant each)."""
    n = instance.instants
    remaining: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for t, c, j in m.ARCS:
        value = m.z[t, c, j].value
        units = round(value) if value is not None else 0
        if units > 0:
            remaining.setdefault((t, c), []).append((j, units))
    paths = [[instance.start] for _ in range(robots)]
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
    for t, c in m.E:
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
