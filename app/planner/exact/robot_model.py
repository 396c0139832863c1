"""RP(T, R, kappa) of the paper (Sec. IV) as a Pyomo model, one function per family.

Index conventions: 0-based instants t = 0..N-1 (paper t_1..t_N), robots r = 0..R-1, free cells
c = 0..F-1. Variables l[r,t,c] and e[t,c] exist only where cell c is reachable by instant t (at
most t moves from the start); elsewhere they are 0 by construction. The products of eq. 8 are
linearised exactly: l[r,t,c] * l[r,t+1,c'] by arc variables x[r,t,c,c'] with flow conservation,
(1 - e[t,c]) * l[r,t+1,c] by s[r,t+1,c] with its McCormick envelope.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import pyomo.environ as pyo

from app.planner.compile.bounds import ExplorationBound
from app.planner.compile.instance import Instance
from app.planner.compile.solution import explored_sets, replay
from app.planner.types.stopping import Stopper, polled

Objective = Literal["completion", "coverage"]


class Horizon(Protocol):
    """What the objective families need of an index (:class:`ModelIndex` or the flow model's)."""

    @property
    def robots(self) -> int: ...
    @property
    def instants(self) -> int: ...
    @property
    def reach(self) -> list[list[int]]: ...
    @property
    def stop(self) -> Stopper: ...


@dataclass(frozen=True)
class ModelIndex:
    robots: int
    instants: int
    reach: list[list[int]]
    """reach[t]: cells reachable by instant t."""
    arcs: list[tuple[int, int]]
    """(c, c') pairs with c' = c or a neighbour of c."""
    stop: Stopper
    """Polled between families and every thousand constraints (the build can take minutes)."""


def _index(instance: Instance, robots: int, stop: Stopper) -> ModelIndex:
    n = instance.instants
    dist = instance.distance
    reach = [[c for c, d in enumerate(dist) if 0 <= d <= t] for t in range(n)]
    grid = instance.grid
    arcs = [(c, c) for c in range(grid.free_count)] + [
        (c, j) for c in range(grid.free_count) for j in grid.neighbours[c]
    ]
    return ModelIndex(robots, n, reach, arcs, stop)


def add_position_variables(m: pyo.ConcreteModel, ix: ModelIndex, start: int) -> None:
    """l[r,t,c] = 1 when robot r is at cell c at instant t; every robot starts at the start cell."""
    m.L_INDEX = pyo.Set(
        dimen=3,
        initialize=[(r, t, c) for r in range(ix.robots) for t in range(ix.instants) for c in ix.reach[t]],
    )
    # Sparse (dense=False): each variable is made when a constraint first uses it, inside the
    # polled rules, so that a deadline is seen during a large build; HiGHS gets the same model.
    m.l = pyo.Var(m.L_INDEX, domain=pyo.Binary, dense=False)
    for r in range(ix.robots):
        m.l[r, 0, start].fix(1)


def add_one_place_per_robot(m: pyo.ConcreteModel, ix: ModelIndex) -> None:
    """Eq. 2: sum_c l[r,t,c] = 1 for every robot r and instant t."""
    m.one_place = pyo.Constraint(
        range(ix.robots),
        range(ix.instants),
        rule=polled(ix.stop, lambda m, r, t: sum(m.l[r, t, c] for c in ix.reach[t]) == 1),
    )


def add_moves(m: pyo.ConcreteModel, ix: ModelIndex, instance: Instance) -> None:
    """Eq. 3: l[r,t+1,c'] <= sum of l[r,t,.] over c' and its neighbours, as an arc flow.

    x[r,t,c,c'] = l[r,t,c] * l[r,t+1,c'] for c' in {c} U N(c): the out-flow of (t, c) equals
    l[r,t,c] and the in-flow of (t+1, c') equals l[r,t+1,c']. With binary l this forces x to the
    product (the exact linearisation of eq. 8's motion term) and implies eq. 3.
    """
    dist = instance.distance
    x_index = [
        (r, t, c, j)
        for r in range(ix.robots)
        for t in range(ix.instants - 1)
        for c, j in ix.arcs
        if 0 <= dist[c] <= t
    ]
    m.X_INDEX = pyo.Set(dimen=4, initialize=x_index)
    m.x = pyo.Var(m.X_INDEX, bounds=(0, 1), dense=False)
    out_arcs: dict[tuple[int, int, int], list[tuple[int, int, int, int]]] = {}
    in_arcs: dict[tuple[int, int, int], list[tuple[int, int, int, int]]] = {}
    for key in x_index:
        r, t, c, j = key
        out_arcs.setdefault((r, t, c), []).append(key)
        in_arcs.setdefault((r, t + 1, j), []).append(key)
    out_keys = [k for k in m.L_INDEX if k[1] < ix.instants - 1]
    in_keys = [k for k in m.L_INDEX if k[1] > 0]
    ix.stop.check()
    m.flow_out = pyo.Constraint(
        out_keys,
        rule=polled(ix.stop, lambda m, r, t, c: sum(m.x[a] for a in out_arcs[r, t, c]) == m.l[r, t, c]),
    )
    m.flow_in = pyo.Constraint(
        in_keys,
        rule=polled(ix.stop, lambda m, r, t, c: sum(m.x[a] for a in in_arcs[r, t, c]) == m.l[r, t, c]),
    )


def _e(m: pyo.ConcreteModel, t: int, c: int) -> object:
    return m.e[t, c] if (t, c) in m.E_INDEX else 0


def add_exploration_tracking(m: pyo.ConcreteModel, ix: ModelIndex, start: int) -> None:
    """Eqs. 4-6: e[t,c] is 1 exactly when some robot has been at c at some instant <= t.

    Eq. 4  e[t,c] <= e[t-1,c] + sum_r l[r,t,c]
    Eq. 5  e[t,c] >= e[t-1,c]
    Eq. 6  |R| e[t,c] >= sum_r l[r,t,c], written per robot (e[t,c] >= l[r,t,c]): the same
           integer points, a tighter relaxation.
    """
    m.E_INDEX = pyo.Set(dimen=2, initialize=[(t, c) for t in range(ix.instants) for c in ix.reach[t]])
    m.e = pyo.Var(m.E_INDEX, domain=pyo.Binary, dense=False)
    m.e[0, start].fix(1)
    rest = [(t, c) for (t, c) in m.E_INDEX if t > 0]
    m.explored_upper = pyo.Constraint(
        rest,
        rule=polled(
            ix.stop,
            lambda m, t, c: m.e[t, c] <= _e(m, t - 1, c) + sum(m.l[r, t, c] for r in range(ix.robots)),
        ),
    )
    m.explored_monotone = pyo.Constraint(
        [(t, c) for (t, c) in rest if (t - 1, c) in m.E_INDEX],
        rule=polled(ix.stop, lambda m, t, c: m.e[t, c] >= m.e[t - 1, c]),
    )
    m.explored_visit = pyo.Constraint(
        [(r, t, c) for r in range(ix.robots) for (t, c) in rest],
        rule=polled(ix.stop, lambda m, r, t, c: m.e[t, c] >= m.l[r, t, c]),
    )


def add_sensing_indicator(m: pyo.ConcreteModel, ix: ModelIndex, start: int) -> None:
    """s[r,t,c] = (1 - e[t-1,c]) * l[r,t,c] (eq. 8's sensing and transmission product).

    McCormick envelope, exact for binary l and e: s >= l - e, s <= l, s <= 1 - e, s >= 0.
    """
    keys = [(r, t, c) for (r, t, c) in m.L_INDEX if t > 0 and c != start]
    m.S_INDEX = pyo.Set(dimen=3, initialize=keys)
    m.s = pyo.Var(m.S_INDEX, bounds=(0, 1), dense=False)
    m.sensing_lower = pyo.Constraint(
        keys, rule=polled(ix.stop, lambda m, r, t, c: m.s[r, t, c] >= m.l[r, t, c] - _e(m, t - 1, c))
    )
    m.sensing_upper_l = pyo.Constraint(
        keys, rule=polled(ix.stop, lambda m, r, t, c: m.s[r, t, c] <= m.l[r, t, c])
    )
    m.sensing_upper_e = pyo.Constraint(
        [k for k in keys if (k[1] - 1, k[2]) in m.E_INDEX],
        rule=polled(ix.stop, lambda m, r, t, c: m.s[r, t, c] <= 1 - m.e[t - 1, c]),
    )


def add_battery(m: pyo.ConcreteModel, ix: ModelIndex, instance: Instance) -> None:
    """Eq. 8, in joules (powers times epoch_s):

    b[r,t+1] = b[r,t] - (P_RX + P_idle) dt - sum_{c != c'} P_move(c,c') dt x[r,t,c,c']
               - sum_c (P_SEN + P_TX(c)) dt s[r,t+1,c],     0 <= b[r,t] <= B_max, b[r,0] = B_max.
    """
    energy = instance.energy
    grid = instance.grid
    m.b = pyo.Var(range(ix.robots), range(ix.instants), bounds=(0, energy.battery_j))
    for r in range(ix.robots):
        m.b[r, 0].fix(energy.battery_j)
    moves: dict[tuple[int, int], list[tuple[tuple[int, int, int, int], float]]] = {}
    for key in m.X_INDEX:
        r, t, c, j = key
        if c != j:
            moves.setdefault((r, t), []).append((key, energy.move_j(grid, c, j)))
    senses: dict[tuple[int, int], list[int]] = {}
    for r, t, c in m.S_INDEX:
        senses.setdefault((r, t), []).append(c)
    ix.stop.check()

    def rule(m: pyo.ConcreteModel, r: int, t: int) -> object:
        motion = sum(cost * m.x[key] for key, cost in moves.get((r, t), []))
        sensing = sum(energy.explore_j[c] * m.s[r, t + 1, c] for c in senses.get((r, t + 1), []))
        return m.b[r, t + 1] == m.b[r, t] - energy.fixed_j - motion - sensing

    m.battery = pyo.Constraint(range(ix.robots), range(ix.instants - 1), rule=polled(ix.stop, rule))


def add_target(m: pyo.ConcreteModel, ix: Horizon, required: int) -> None:
    """Eq. 1: sum_c e[t_N, c] >= kappa |AB|, i.e. at least K = ceil(kappa F) cells by t_N."""
    last = ix.instants - 1
    m.target = pyo.Constraint(expr=sum(m.e[last, c] for c in ix.reach[last]) >= required)


def add_completion_indicator(m: pyo.ConcreteModel, ix: Horizon, required: int, earliest: int) -> None:
    """Eq. 7: sum_c e[t,c] >= kappa (1 - d_t) |AB|; d_t = 1 while fewer than K cells are explored.

    Valid strengthening: d is non-increasing (explored counts never fall), and d_t = 1 for every
    t before ``earliest``, the counting lower bound on completion.
    """
    m.d = pyo.Var(range(ix.instants), domain=pyo.Binary)
    m.completion = pyo.Constraint(
        range(ix.instants),
        rule=polled(ix.stop, lambda m, t: sum(m.e[t, c] for c in ix.reach[t]) >= required * (1 - m.d[t])),
    )
    m.completion_monotone = pyo.Constraint(range(ix.instants - 1), rule=lambda m, t: m.d[t] >= m.d[t + 1])
    for t in range(min(earliest, ix.instants)):
        m.d[t].fix(1)


def add_objective(
    m: pyo.ConcreteModel, ix: Horizon, bound: ExplorationBound, required: int, objective: Objective
) -> None:
    """ "completion": eq. 9, min sum_t d_t, with eqs. 1 and 7; "coverage": max sum_c e[t_N, c].
    Shared by the per-robot model and the flow relaxation (both index e[t,c] by ``ix.reach``)."""
    last = ix.instants - 1
    if objective == "coverage":
        m.objective = pyo.Objective(expr=sum(m.e[last, c] for c in ix.reach[last]), sense=pyo.maximize)
        return
    earliest = bound.completion_lower_bound(ix.robots, required) or 0
    add_target(m, ix, required)
    add_completion_indicator(m, ix, required, earliest)
    m.objective = pyo.Objective(expr=sum(m.d[t] for t in range(ix.instants)), sense=pyo.minimize)


def add_exploration_count_cut(m: pyo.ConcreteModel, ix: ModelIndex) -> None:
    """Valid cut: every cell explored after t_1 was entered unexplored by some robot, so
    sum_c e[t,c] <= 1 + sum_{r, t' <= t, c} s[r,t',c]."""
    by_t: dict[int, list[tuple[int, int, int]]] = {}
    for key in m.S_INDEX:
        by_t.setdefault(key[1], []).append(key)

    def rule(m: pyo.ConcreteModel, t: int) -> object:
        sensed = sum(m.s[k] for tt in range(1, t + 1) for k in by_t.get(tt, []))
        return sum(m.e[t, c] for c in ix.reach[t]) <= 1 + sensed

    if not m.S_INDEX:
        return
    m.exploration_count = pyo.Constraint(range(1, ix.instants), rule=polled(ix.stop, rule, every=10))


def add_symmetry_breaking(m: pyo.ConcreteModel, ix: ModelIndex) -> None:
    """Identical robots: order them by the number of cells they explore first (non-increasing).
    Any plan can be relabelled to satisfy this, so no optimum is cut off."""
    per_robot: dict[int, list[tuple[int, int, int]]] = {r: [] for r in range(ix.robots)}
    for key in m.S_INDEX:
        per_robot[key[0]].append(key)
    if not m.S_INDEX:
        return  # no cell besides the start is reachable: nothing to order
    m.symmetry = pyo.Constraint(
        range(ix.robots - 1),
        rule=lambda m, r: sum(m.s[k] for k in per_robot[r]) >= sum(m.s[k] for k in per_robot[r + 1]),
    )


def add_energy_cut(m: pyo.ConcreteModel, ix: ModelIndex, bound: ExplorationBound) -> None:
    """Valid cut from the energy counting bound: each robot enters at most m unexplored cells."""
    per_robot: dict[int, list[tuple[int, int, int]]] = {r: [] for r in range(ix.robots)}
    for key in m.S_INDEX:
        per_robot[key[0]].append(key)
    cap = bound.exploring_moves_per_robot
    if not m.S_INDEX:
        return
    m.energy_cap = pyo.Constraint(
        range(ix.robots), rule=lambda m, r: sum(m.s[k] for k in per_robot[r]) <= cap
    )


def build_model(
    instance: Instance,
    robots: int,
    bound: ExplorationBound,
    objective: Objective = "completion",
    stop: Stopper | None = None,
) -> pyo.ConcreteModel:
    """RP(T, R, kappa) for ``robots`` robots.

    objective "completion": eq. 9, min sum_t d_t subject to eqs. 1-8.
    objective "coverage": max sum_c e[t_N, c] subject to eqs. 2-6 and 8 (the best a fleet can do
    when eq. 1 cannot be met).
    ``stop`` is checked between families and inside them (StopRequested, DeadlineReached).
    """
    ix = _index(instance, robots, stop or Stopper())
    m = pyo.ConcreteModel(name=f"RP_R{robots}")
    families: list[Callable[[], None]] = [
        lambda: add_position_variables(m, ix, instance.start),
        lambda: add_one_place_per_robot(m, ix),
        lambda: add_moves(m, ix, instance),
        lambda: add_exploration_tracking(m, ix, instance.start),
        lambda: add_sensing_indicator(m, ix, instance.start),
        lambda: add_battery(m, ix, instance),
        lambda: add_exploration_count_cut(m, ix),
        lambda: add_energy_cut(m, ix, bound),
        lambda: add_symmetry_breaking(m, ix),
    ]
    for add in families:
        ix.stop.check()
        add()
    ix.stop.check()
    add_objective(m, ix, bound, instance.required_cells, objective)
    return m


def robot_paths(m: pyo.ConcreteModel, robots: int, instants: int) -> list[list[int]]:
    """Read each robot's cell at each instant from a solved model's l values."""
    paths: list[list[int]] = [[-1] * instants for _ in range(robots)]
    for r, t, c in m.L_INDEX:
        value = m.l[r, t, c].value
        if value is not None and value > 0.5:
            paths[r][t] = c
    return paths


def set_start_values(m: pyo.ConcreteModel, instance: Instance, paths: list[list[int]]) -> None:
    """Give every variable its value in the plan ``paths`` (a MIP start for HiGHS).

    ``paths`` must respect the symmetry order (robots by cells explored first, non-increasing)."""
    robots, n = len(paths), instance.instants
    explored_at = explored_sets(paths)
    for r, t, c in m.L_INDEX:
        if not m.l[r, t, c].fixed:
            m.l[r, t, c].set_value(1 if paths[r][t] == c else 0)
    for r, t, c, j in m.X_INDEX:
        m.x[r, t, c, j].set_value(1 if paths[r][t] == c and paths[r][t + 1] == j else 0)
    for t, c in m.E_INDEX:
        if not m.e[t, c].fixed:
            m.e[t, c].set_value(1 if c in explored_at[t] else 0)
    for r, t, c in m.S_INDEX:
        m.s[r, t, c].set_value(1 if paths[r][t] == c and c not in explored_at[t - 1] else 0)
    battery = replay(instance.grid, instance.energy, paths).battery_j
    for r in range(robots):
        for t in range(1, n):
            m.b[r, t].set_value(max(0.0, battery[r][t]))
    if hasattr(m, "d"):
        k = instance.required_cells
        for t in range(n):
            if not m.d[t].fixed:
                m.d[t].set_value(1 if len(explored_at[t]) < k else 0)
