"""The variable and constraint families that RP(T, R, kappa) and its flow relaxation share.

Both models index e[t,c] by the cells reachable at each instant (``E_INDEX``, from
``Horizon.reach``) and differ in how they count robots: the per-robot model sums l[r,t,c] over
r, the flow model counts the arc flow into (t, c). A family that needs that count takes it as
an :data:`Arrivals` function, so one function writes the equation for both models. The sensing
variables s are the models' own (one per robot, or aggregated); the families here that read
them take their keys grouped by instant.

Paper equations (Sec. IV), 0-based instants t = 0..N-1 (the paper's t_1..t_N).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any, Literal, Protocol, TypeVar

import pyomo.environ as pyo

from app.planner.compile.bounds import ExplorationBound
from app.planner.compile.robots import Robot
from app.planner.types.stopping import Stopper, polled

Objective = Literal["completion", "coverage"]

T = TypeVar("T")

TERM_POLL_EVERY = 5_000
"""Terms of one long sum (a row or a cut over the whole model) between two polls of the stop."""

Arrivals = Callable[[pyo.ConcreteModel, int, int], Any]
"""(m, t, c) -> sum_r l[r,t,c]: the robots at cell c at instant t, as a Pyomo expression."""


class Horizon(Protocol):
    """What the shared families need of a model's index (``ModelIndex`` or ``FlowIndex``)."""

    @property
    def robots(self) -> int: ...
    @property
    def team(self) -> tuple[Robot, ...]:
        """The trial's robots (their kinds, starts and first batteries)."""
        ...

    @property
    def fixed_start(self) -> int | None:
        """The one cell every robot starts at (None: robots choose among launch points)."""
        ...

    @property
    def explored_before(self) -> frozenset[int]:
        """Cells explored at t_1 besides the robots' cells (replanning; empty for a mission)."""
        ...

    @property
    def instants(self) -> int: ...
    @property
    def reach(self) -> list[list[int]]:
        """reach[t]: the cells reachable by instant t."""
        ...

    @property
    def stop(self) -> Stopper: ...


def polled_terms(stop: Stopper, terms: Iterable[T], every: int = TERM_POLL_EVERY) -> Iterator[T]:
    """``terms`` as they are, checking ``stop`` every ``every`` of them: a single constraint of a
    million terms is interrupted within a fraction of a second (the sum built is the same)."""
    for i, term in enumerate(terms, 1):
        if i % every == 0:
            stop.check()
        yield term


def explored(m: pyo.ConcreteModel, t: int, c: int) -> Any:
    """e[t,c], or 0 where c is not reachable by t (so not explored) and before t_1."""
    return m.e[t, c] if (t, c) in m.E_INDEX else 0


def add_exploration_variables(m: pyo.ConcreteModel, ix: Horizon) -> None:
    """e[t,c] = 1 when cell c is explored by instant t (eqs. 4-6); the start is explored at t_1
    (with several launch points, the launch cells robots start at: eq. 4 at t_1 and eq. 6).

    Only where c is reachable by t: elsewhere e is 0 by construction."""
    m.E_INDEX = pyo.Set(dimen=2, initialize=[(t, c) for t in range(ix.instants) for c in ix.reach[t]])
    # Sparse (dense=False): each variable is made when a constraint first uses it, inside the
    # polled rules, so that a stop is seen during a large build; HiGHS gets the same model.
    m.e = pyo.Var(m.E_INDEX, domain=pyo.Binary, dense=False)
    if ix.fixed_start is not None:
        m.e[0, ix.fixed_start].fix(1)
    for c in ix.explored_before:
        m.e[0, c].fix(1)


def explored_at_start(m: pyo.ConcreteModel, ix: Horizon) -> Any:
    """Cells explored at t_1: 1 (the start) and the cells explored before, or sum_c e[0,c]."""
    if ix.fixed_start is not None:
        return 1 + len(ix.explored_before - {ix.fixed_start})
    return sum(m.e[0, c] for c in ix.reach[0])  # reach[0] holds the cells explored before t_1


def _explored_rows(m: pyo.ConcreteModel, ix: Horizon) -> list[tuple[int, int]]:
    """Where eqs. 4 and 6 apply: t >= 1, and t = 0 when robots choose their launch point
    (not at the cells explored before t_1)."""
    first = 1 if ix.fixed_start is not None else 0
    return [(t, c) for (t, c) in m.E_INDEX if t >= first and not (t == 0 and c in ix.explored_before)]


def _after_start(m: pyo.ConcreteModel) -> list[tuple[int, int]]:
    return [(t, c) for (t, c) in m.E_INDEX if t > 0]


def add_explored_upper(m: pyo.ConcreteModel, ix: Horizon, arrivals: Arrivals) -> None:
    """Eq. 4: e[t,c] <= e[t-1,c] + sum_r l[r,t,c], for t >= 1 (a cell becomes explored only
    when a robot is there); at t = 0 too (e[-1,c] = 0) when robots choose their launch point."""
    m.explored_upper = pyo.Constraint(
        _explored_rows(m, ix),
        rule=polled(ix.stop, lambda m, t, c: m.e[t, c] <= explored(m, t - 1, c) + arrivals(m, t, c)),
    )


def add_explored_monotone(m: pyo.ConcreteModel, ix: Horizon) -> None:
    """Eq. 5: e[t,c] >= e[t-1,c] (an explored cell stays explored)."""
    m.explored_monotone = pyo.Constraint(
        [(t, c) for (t, c) in _after_start(m) if (t - 1, c) in m.E_INDEX],
        rule=polled(ix.stop, lambda m, t, c: m.e[t, c] >= m.e[t - 1, c]),
    )


def sensed_by_instant(keys: Iterable[tuple[int, ...]], instant_at: int) -> dict[int, list[tuple[int, ...]]]:
    """The keys of the sensing variables s grouped by their instant, ``key[instant_at]``, each
    group in the keys' order."""
    by_t: dict[int, list[tuple[int, ...]]] = {}
    for key in keys:
        by_t.setdefault(key[instant_at], []).append(key)
    return by_t


def add_exploration_count_cut(
    m: pyo.ConcreteModel, ix: Horizon, sensed: Mapping[int, Sequence[tuple[int, ...]]]
) -> None:
    """Valid cut: every cell explored after t_1 (all but the start) was entered unexplored by some
    robot, which paid its sensing there (eq. 8's s term), so

        sum_c e[t,c] <= E_1 + sum_{t' <= t} sum_{k in sensed[t']} s[k]      for t >= 1,

    E_1 the cells explored at t_1 (:func:`explored_at_start`).

    No plan is cut off: each cell counted on the left has at least one sensing entry on the right.
    Nothing to write when no cell besides the start is reachable (no s)."""
    if not any(sensed.values()):
        return

    def rule(m: pyo.ConcreteModel, t: int) -> object:
        entries = sum(polled_terms(ix.stop, (m.s[k] for tt in range(1, t + 1) for k in sensed.get(tt, []))))
        return sum(m.e[t, c] for c in ix.reach[t]) <= explored_at_start(m, ix) + entries

    m.exploration_count = pyo.Constraint(range(1, ix.instants), rule=polled(ix.stop, rule, every=10))


def add_target(m: pyo.ConcreteModel, ix: Horizon, required: int) -> None:
    """Eq. 1: sum_c e[t_N, c] >= kappa |AB|, i.e. at least K = ceil(kappa F) cells by t_N."""
    last = ix.instants - 1
    m.target = pyo.Constraint(expr=sum(m.e[last, c] for c in ix.reach[last]) >= required)


def add_completion_indicator(m: pyo.ConcreteModel, ix: Horizon, required: int, earliest: int) -> None:
    """Eq. 7: sum_c e[t,c] >= kappa (1 - d_t) |AB|; d_t = 1 while fewer than K cells are explored.

    Valid strengthening: d is non-increasing (explored counts never fall, eq. 5), and d_t = 1 for
    every t before ``earliest``, the counting lower bound on completion (bounds.py: fewer than K
    cells can be explored by then).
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
    """ "completion": eq. 9, min sum_t d_t, with eqs. 1 and 7; "coverage": max sum_c e[t_N, c]
    (the most a fleet can explore when eq. 1 cannot be met)."""
    last = ix.instants - 1
    if objective == "coverage":
        m.objective = pyo.Objective(expr=sum(m.e[last, c] for c in ix.reach[last]), sense=pyo.maximize)
        return
    earliest = bound.completion_lower_bound(ix.team, required) or 0
    add_target(m, ix, required)
    add_completion_indicator(m, ix, required, earliest)
    m.objective = pyo.Objective(expr=sum(m.d[t] for t in range(ix.instants)), sense=pyo.minimize)
