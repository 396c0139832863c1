"""RP(T, R, kappa) of the paper (Sec. IV) as a Pyomo model, one function per family.

The families the flow relaxation shares (e and eqs. 1, 4, 5, 7, 9, the exploration-count cut)
are in :mod:`app.planner.exact.constraints`; the per-robot ones (l, x, s, b and eqs. 2, 3, 6, 8,
the energy cut and the symmetry breaking) are here, in the order :func:`build_model` adds them.

Index conventions: 0-based instants t = 0..N-1 (paper t_1..t_N), robots r = 0..R-1, free cells
c = 0..F-1. Variables l[r,t,c] and e[t,c] exist only where cell c is reachable by instant t (at
most t moves from the start); elsewhere they are 0 by construction. The products of eq. 8 are
linearised exactly: l[r,t,c] * l[r,t+1,c'] by arc variables x[r,t,c,c'] with flow conservation,
(1 - e[t,c]) * l[r,t+1,c] by s[r,t+1,c] with its McCormick envelope.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pyomo.environ as pyo

from app.planner.compile.bounds import ExplorationBound
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import Solution, explored_sets
from app.planner.exact.constraints import (
    Arrivals,
    Objective,
    add_exploration_count_cut,
    add_exploration_variables,
    add_explored_monotone,
    add_explored_upper,
    add_objective,
    explored,
    sensed_by_instant,
)
from app.planner.types.stopping import Stopper, polled

__all__ = [
    "ModelIndex",
    "Objective",
    "add_objective",
    "build_model",
    "robot_paths",
    "set_start_values",
]


@dataclass(frozen=True)
class ModelIndex:
    team: tuple[Robot, ...]
    """The trial's robots: robot r of the model is team[r]."""
    fixed_start: int | None
    """The one cell every robot starts at (None: robots choose among launch points)."""
    explored_before: frozenset[int]
    """Cells explored at t_1 besides the robots' cells (replanning)."""
    instants: int
    reach: list[list[int]]
    """reach[t]: cells reachable by instant t."""
    arcs: list[tuple[int, int]]
    """(c, c') pairs with c' = c or a neighbour of c."""
    stop: Stopper
    """Polled between families and every thousand constraints (the build can take minutes)."""

    @property
    def robots(self) -> int:
        return len(self.team)


def _index(instance: Instance, team: tuple[Robot, ...], stop: Stopper) -> ModelIndex:
    n = instance.instants
    dist = instance.distance
    before = instance.explored_at_start
    # Cells explored before t_1 count at every instant, reachable or not (their e is fixed to 1).
    reach = [[c for c, d in enumerate(dist) if 0 <= d <= t or c in before] for t in range(n)]
    grid = instance.grid
    arcs = [(c, c) for c in range(grid.free_count)] + [
        (c, j) for c in range(grid.free_count) for j in grid.neighbours[c]
    ]
    starts = {c for robot in team for c in robot.starts}
    fixed = next(iter(starts)) if len(starts) == 1 else None
    return ModelIndex(team, fixed, before, n, reach, arcs, stop)


def add_position_variables(m: pyo.ConcreteModel, ix: ModelIndex, instance: Instance) -> None:
    """l[r,t,c] = 1 when robot r is at cell c at instant t; every robot starts at the start cell,
    or at one of its starts within each launch point's max_robots: sum_r l[r,0,c] <= max."""
    m.L_INDEX = pyo.Set(
        dimen=3,
        initialize=[(r, t, c) for r in range(ix.robots) for t in range(ix.instants) for c in ix.reach[t]],
    )
    # Sparse (dense=False): each variable is made when a constraint first uses it, inside the
    # polled rules, so that a deadline is seen during a large build; HiGHS gets the same model.
    m.l = pyo.Var(m.L_INDEX, domain=pyo.Binary, dense=False)
    if ix.fixed_start is not None:
        for r in range(ix.robots):
            m.l[r, 0, ix.fixed_start].fix(1)
    else:
        for r, robot in enumerate(ix.team):
            for c in ix.reach[0]:
                if c not in robot.starts:
                    m.l[r, 0, c].fix(0)
    sent = [r for r, robot in enumerate(ix.team) if robot.robot_id is None]
    limited = [p for p in instance.launch if p.max_robots is not None and p.max_robots < len(sent)]
    if not limited:
        return
    m.launch_limit = pyo.Constraint(
        range(len(limited)),
        rule=lambda m, i: sum(m.l[r, 0, limited[i].cell] for r in sent) <= limited[i].max_robots,
    )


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
        rule=polled(
            ix.stop, lambda m, r, t, c: sum(m.x[a] for a in out_arcs.get((r, t, c), [])) == m.l[r, t, c]
        ),
    )
    m.flow_in = pyo.Constraint(
        in_keys,
        rule=polled(
            ix.stop, lambda m, r, t, c: sum(m.x[a] for a in in_arcs.get((r, t, c), [])) == m.l[r, t, c]
        ),
    )


def robots_at(ix: ModelIndex) -> Arrivals:
    """sum_r l[r,t,c], the left side of eq. 6 and the arrivals of eq. 4."""
    return lambda m, t, c: sum(m.l[r, t, c] for r in range(ix.robots))


def add_explored_by_each_robot(m: pyo.ConcreteModel, ix: ModelIndex) -> None:
    """Eq. 6, |R| e[t,c] >= sum_r l[r,t,c] (a cell where a robot is is explored), written per
    robot, e[t,c] >= l[r,t,c]: the same integer points (l and e are binary), a tighter relaxation.
    From t_1 on when robots choose their launch point (else t_1 is fixed)."""
    first = 1 if ix.fixed_start is not None else 0
    m.explored_visit = pyo.Constraint(
        [(r, t, c) for r in range(ix.robots) for (t, c) in m.E_INDEX if t >= first],
        rule=polled(ix.stop, lambda m, r, t, c: m.e[t, c] >= m.l[r, t, c]),
    )


def add_sensing_indicator(m: pyo.ConcreteModel, ix: ModelIndex) -> None:
    """s[r,t,c] = (1 - e[t-1,c]) * l[r,t,c] (eq. 8's sensing and transmission product).

    McCormick envelope, exact for binary l and e: s >= l - e, s <= l, s <= 1 - e, s >= 0.
    """
    keys = [(r, t, c) for (r, t, c) in m.L_INDEX if t > 0 and c != ix.fixed_start]
    m.S_INDEX = pyo.Set(dimen=3, initialize=keys)
    m.s = pyo.Var(m.S_INDEX, bounds=(0, 1), dense=False)
    m.sensing_lower = pyo.Constraint(
        keys, rule=polled(ix.stop, lambda m, r, t, c: m.s[r, t, c] >= m.l[r, t, c] - explored(m, t - 1, c))
    )
    m.sensing_upper_l = pyo.Constraint(
        keys, rule=polled(ix.stop, lambda m, r, t, c: m.s[r, t, c] <= m.l[r, t, c])
    )
    m.sensing_upper_e = pyo.Constraint(
        [k for k in keys if (k[1] - 1, k[2]) in m.E_INDEX],
        rule=polled(ix.stop, lambda m, r, t, c: m.s[r, t, c] <= 1 - m.e[t - 1, c]),
    )


def add_battery(m: pyo.ConcreteModel, ix: ModelIndex, instance: Instance) -> None:
    """Eq. 8, in joules (powers times epoch_s), with robot r's kind's powers:

    b[r,t+1] = b[r,t] - (P_RX + P_idle) dt h[r,t] - sum_{c != c'} P_move(c,c') dt x[r,t,c,c']
               - sum_c (P_SEN + P_TX(c)) dt s[r,t+1,c],     0 <= b[r,t] <= b[r,0],

    b[r,0] = B_max (or the battery a robot in the field reported). h[r,t] = 1 when transition t
    is one of robot r's charged transitions (:mod:`app.planner.compile.horizon`):

    - "trt": h = 1 (the paper's eq. 8);
    - "completion": h[r,t] = d_t of eq. 7, 1 exactly while fewer than K cells are explored
      (t < tau). A d_t of 1 past tau only charges more, and minimising eq. 9 sets it to 0; with
      the "coverage" objective the target is not met, and h = 1;
    - "last_move": h[r,t] = a[r,t] in [0, 1] with a[r,t] >= a[r,t+1] and a[r,t] >= the robot's
      moves at t, sum_{c != c'} x[r,t,c,c']. So a[r,t] >= 1 up to the robot's last move, and it
      may be 0 after; a continuous a is exact because a larger one only charges more.

    Paths are cut at tau when read (the robots stay after it, which every mode allows), so
    moves a model solution makes after tau cost nothing in the plan.
    """
    energies = [instance.kinds[robot.kind].energy for robot in ix.team]
    grid = instance.grid
    m.b = pyo.Var(range(ix.robots), range(ix.instants), bounds=lambda m, r, t: (0, ix.team[r].battery_j))
    for r in range(ix.robots):
        m.b[r, 0].fix(ix.team[r].battery_j)
    moves: dict[tuple[int, int], list[tuple[tuple[int, int, int, int], float]]] = {}
    for key in m.X_INDEX:
        r, t, c, j = key
        if c != j:
            moves.setdefault((r, t), []).append((key, energies[r].move_j(grid, c, j)))
    senses: dict[tuple[int, int], list[int]] = {}
    for r, t, c in m.S_INDEX:
        senses.setdefault((r, t), []).append(c)
    ix.stop.check()

    charged = _charged_transitions(m, ix, instance, moves)

    def rule(m: pyo.ConcreteModel, r: int, t: int) -> object:
        energy = energies[r]
        motion = sum(cost * m.x[key] for key, cost in moves.get((r, t), []))
        sensing = sum(energy.explore_j[c] * m.s[r, t + 1, c] for c in senses.get((r, t + 1), []))
        return m.b[r, t + 1] == m.b[r, t] - energy.fixed_j * charged(r, t) - motion - sensing

    m.battery = pyo.Constraint(range(ix.robots), range(ix.instants - 1), rule=polled(ix.stop, rule))


def _charged_transitions(
    m: pyo.ConcreteModel,
    ix: ModelIndex,
    instance: Instance,
    moves: dict[tuple[int, int], list[tuple[tuple[int, int, int, int], float]]],
) -> Callable[[int, int], Any]:
    """h[r,t] of :func:`add_battery`: 1, d_t, or a[r,t] with its constraints."""
    horizon = instance.energy_horizon
    if horizon == "completion" and hasattr(m, "d"):
        return lambda r, t: m.d[t]
    if horizon != "last_move":
        return lambda r, t: 1
    steps = range(ix.instants - 1)
    m.powered = pyo.Var(range(ix.robots), steps, bounds=(0, 1))
    m.powered_monotone = pyo.Constraint(
        range(ix.robots), range(ix.instants - 2), rule=lambda m, r, t: m.powered[r, t] >= m.powered[r, t + 1]
    )
    m.powered_moving = pyo.Constraint(
        [(r, t) for r in range(ix.robots) for t in steps if moves.get((r, t))],
        rule=polled(ix.stop, lambda m, r, t: m.powered[r, t] >= sum(m.x[key] for key, _ in moves[(r, t)])),
    )
    return lambda r, t: m.powered[r, t]


def _sensed_by_robot(m: pyo.ConcreteModel, ix: ModelIndex) -> dict[int, list[tuple[int, int, int]]]:
    per_robot: dict[int, list[tuple[int, int, int]]] = {r: [] for r in range(ix.robots)}
    for key in m.S_INDEX:
        per_robot[key[0]].append(key)
    return per_robot


def add_energy_cut(m: pyo.ConcreteModel, ix: ModelIndex, bound: ExplorationBound) -> None:
    """Valid cut from the energy counting bound (bounds.py): after the fixed draw of eq. 8 on all
    N - 1 transitions, each exploring move costs at least a straight move plus the sensing and
    transmission of a distinct cell, so robot r enters at most m_r unexplored cells:
    sum_{t,c} s[r,t,c] <= m_r (``bound.exploring_moves(robot)``, e(1) of its kind and battery)."""
    if not m.S_INDEX:
        return  # no cell besides the start is reachable
    per_robot = _sensed_by_robot(m, ix)
    caps = [bound.exploring_moves(robot) for robot in ix.team]
    m.energy_cap = pyo.Constraint(
        range(ix.robots), rule=lambda m, r: sum(m.s[k] for k in per_robot[r]) <= caps[r]
    )


def add_symmetry_breaking(m: pyo.ConcreteModel, ix: ModelIndex) -> None:
    """Valid symmetry breaking (robots of a kind, with the same starts and battery, are
    identical; the team lists them one after another): order them by the cells they explore
    first, sum_{t,c} s[r,t,c] >= sum_{t,c} s[r+1,t,c]. Any plan can be relabelled to satisfy
    this, so no optimum is cut off."""
    if not m.S_INDEX:
        return  # no cell besides the start is reachable: nothing to order
    per_robot = _sensed_by_robot(m, ix)
    m.symmetry = pyo.Constraint(
        [r for r in range(ix.robots - 1) if ix.team[r] == ix.team[r + 1]],
        rule=lambda m, r: sum(m.s[k] for k in per_robot[r]) >= sum(m.s[k] for k in per_robot[r + 1]),
    )


def build_model(
    instance: Instance,
    robots: int | tuple[Robot, ...],
    bound: ExplorationBound,
    objective: Objective = "completion",
    stop: Stopper | None = None,
    symmetry: bool = True,
) -> pyo.ConcreteModel:
    """RP(T, R, kappa) for ``robots`` robots (a number of the fleet's one kind from its one
    start, or a trial's robots). Without ``symmetry``, no order between identical robots (for a
    model some of whose robots are fixed to a plan's paths, which need not respect it).

    objective "completion": eq. 9, min sum_t d_t subject to eqs. 1-8.
    objective "coverage": max sum_c e[t_N, c] subject to eqs. 2-6 and 8 (the best a fleet can do
    when eq. 1 cannot be met).
    ``stop`` is checked between families and inside them (StopRequested, DeadlineReached).
    """
    team = instance.robots((robots,)) if isinstance(robots, int) else robots
    ix = _index(instance, team, stop or Stopper())
    m = pyo.ConcreteModel(name=f"RP_R{ix.robots}")

    def battery() -> None:
        add_battery(m, ix, instance)

    families: list[Callable[[], None]] = [
        lambda: add_position_variables(m, ix, instance),
        lambda: add_one_place_per_robot(m, ix),
        lambda: add_moves(m, ix, instance),
        lambda: add_exploration_variables(m, ix),
        lambda: add_explored_upper(m, ix, robots_at(ix)),
        lambda: add_explored_monotone(m, ix),
        lambda: add_explored_by_each_robot(m, ix),
        lambda: add_sensing_indicator(m, ix),
        *([battery] if instance.energy_horizon != "completion" else []),
        lambda: add_exploration_count_cut(m, ix, sensed_by_instant(m.S_INDEX, instant_at=1)),
        lambda: add_energy_cut(m, ix, bound),
        *([lambda: add_symmetry_breaking(m, ix)] if symmetry else []),
        lambda: add_objective(m, ix, bound, instance.required_cells, objective),
    ]
    if instance.energy_horizon == "completion":
        # The battery charges eq. 7's d_t, which the objective's family declares: last.
        families.append(battery)
    for add in families:
        ix.stop.check()
        add()
    ix.stop.check()
    return m


def robot_paths(m: pyo.ConcreteModel, robots: int, instants: int) -> list[list[int]]:
    """Read each robot's cell at each instant from a solved model's l values."""
    paths: list[list[int]] = [[-1] * instants for _ in range(robots)]
    for r, t, c in m.L_INDEX:
        value = m.l[r, t, c].value
        if value is not None and value > 0.5:
            paths[r][t] = c
    return paths


def set_start_values(
    m: pyo.ConcreteModel, instance: Instance, paths: list[list[int]], team: tuple[Robot, ...] | None = None
) -> None:
    """Give every variable its value in the plan ``paths`` of the model's robots ``team`` (a MIP
    start for HiGHS; ``paths[r]`` is the model's robot r).

    ``paths`` must respect the symmetry order (identical robots by cells explored first,
    non-increasing)."""
    robots, n = len(paths), instance.instants
    team = team if team is not None else instance.robots((robots,))
    # The plan as the energy horizon has it (cut at completion), which is a solution of the model.
    solution = Solution.replayed(instance, paths, team)
    paths = solution.paths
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
    battery = solution.replay.battery_j
    for r in range(robots):
        for t in range(1, n):
            m.b[r, t].set_value(max(0.0, battery[r][t]))
    if hasattr(m, "powered"):
        ends = solution.replay.charged_transitions
        for r, t in m.powered:
            m.powered[r, t].set_value(1 if t < ends[r] else 0)
    if hasattr(m, "d"):
        k = instance.required_cells
        for t in range(n):
            if not m.d[t].fixed:
                m.d[t].set_value(1 if len(explored_at[t]) < k else 0)
