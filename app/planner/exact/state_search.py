"""Exact search over joint robot states, for instances small enough to enumerate.

Where the MILP's relaxation is weak (tiny grids whose batteries bind) branch and bound can take
minutes to prove what an enumeration of states proves in a second. A state at instant t is the
explored set and the robots' (kind, cell, battery) triples, sorted (robots of a kind are
identical). The first layer holds every way the robots can stand at their starts. A state is kept
only if every robot can still pay the fixed draw up to t_N (so it can always finish by staying),
only if the counting bound still lets it reach the goal, and only if no kept state with the same
cells and explored set has every battery at least as full (dominance). Layers are expanded in
time order, so the first layer holding K explored cells gives the minimum completion.

The successors of a state are enumerated group by group (robots sharing a cell and a battery
choose a multiset of moves), and a partial choice is dropped as soon as the counting bound of
its best completion falls short of the goal: the same states are kept as by enumerating every
combination, at a fraction of the work.

Energy horizons (:mod:`app.planner.compile.horizon`): under "trt" (and "completion" when the
goal is coverage, the target not met) every robot keeps the fixed draw to t_N in reserve.
Under "completion" a layer is reached only while every robot pays the draw of each transition
(battery >= 0 after it), which is exactly what a plan completing at that layer pays; each
further cell costs at least the draw, a straight move and its sensing. Under "last_move" a robot
may also power down (battery ``POWERED_DOWN``): it stays and draws nothing from then on, which
is the same as paying the draw to its last move only.

Work is counted in states, deterministically: one unit per state expanded and one per successor
state examined (a complete choice of moves for all robots that the partial bound did not drop,
kept or then dominated). The search gives up (returns None) once ``max_states`` units are spent,
checked as they are counted (mid-layer), and the caller falls back to the MILP. The deadline
ends it the same way; a stop request raises.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass

from app.planner.compile.energy import battery_tolerance_j
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.types.stopping import Stopper

_TOL = 1e-9
_POLL_EVERY = 1024
"""States (work units) between two polls of the stop request and the deadline."""

Move = tuple[int, int, float]
"""(kind, cell, battery after the move) of one robot."""
Robots = tuple[Move, ...]
"""Sorted (kind, cell, battery) triples."""
Key = tuple[int, Robots]
"""(explored-cells bitmask, robots)."""
Parent = tuple[Key, tuple[int, ...]] | None
"""The previous state and, for each robot of this state, its index in the previous one."""
Front = dict[tuple[int, tuple[tuple[int, int], ...]], list[tuple[float, ...]]]
"""Non-dominated battery vectors per (explored set, robot kinds and cells)."""


@dataclass(frozen=True)
class ExactAnswer:
    paths: list[list[int]] | None
    """An optimal plan (None when the target cannot be met)."""
    completion_epochs: int | None
    max_explored: int
    """The most cells the robots can explore by t_N (when the target cannot be met)."""
    robots: tuple[Robot, ...] = ()
    """The robot of each path (paths are in the search's order, not the trial's)."""


Option = tuple[tuple[Move, ...], int, int]
"""One group's multiset of moves, the cells it newly explores (bitmask) and its capacity bound."""


POWERED_DOWN = -1.0
"""The battery of a robot powered down after its last move ("last_move"): it stays and draws
nothing. Below every battery a robot can have, so dominance holds: a robot still on can power
down at no cost."""


class _OutOfWork(Exception):
    """The work limit or the deadline ended the search (internal)."""


class _StateSearch:
    def __init__(
        self,
        instance: Instance,
        team: tuple[Robot, ...],
        goal: str,
        max_states: int,
        stop: Stopper,
        known: int = 1,
        horizon: int | None = None,
    ) -> None:
        grid = instance.grid
        self.instance = instance
        self.team = team
        self.robots = len(team)
        self.energies = [kind.energy for kind in instance.kinds]
        self.goal = goal
        self.max_states = max_states
        self.stop = stop
        self.n = instance.instants
        self.k = instance.required_cells
        self.moves = [(c, *grid.neighbours[c]) for c in range(grid.free_count)]
        # The cheapest exploring move (straight move + sensing) of each kind, for the per-robot
        # capacity bound (with one launch point its cell is never explored by a move).
        sole = instance.launch[0].cell if len(instance.launch) == 1 else -1
        # Energy horizons (module docstring): who owes the fixed draw to t_N, and whether a robot
        # may power down.
        energy_horizon = instance.energy_horizon
        self.owes_to_end = energy_horizon == "trt" or (energy_horizon == "completion" and goal == "coverage")
        self.powers_down = energy_horizon == "last_move"
        self.cheapest_j = [
            e.move_straight_j
            + min((e.explore_j[c] for c in range(grid.free_count) if c != sole), default=0.0)
            + (0.0 if self.owes_to_end else e.fixed_j)
            for e in self.energies
        ]
        self.known = known
        self.horizon = self.n - 1 if horizon is None else min(horizon, self.n - 1)
        """The last instant by which K must be explored (goal "completion")."""
        self.examined = 0

    def run(self) -> ExactAnswer | None:
        n, k = self.n, self.k
        first = self._first_layer()
        if not first:
            return ExactAnswer(None, None, 0, self.team)
        history: list[dict[Key, Parent]] = [first]
        best_key = max(first, key=lambda key: key[0].bit_count())
        best_count, best_t = best_key[0].bit_count(), 0
        if self.goal == "completion" and best_count >= k:
            return self._answer(_trace(history, 0, best_key, n), 0, best_count)
        last = self.horizon if self.goal == "completion" else n - 1
        for t in range(last):
            target = k if self.goal == "completion" else max(best_count, self.known) + 1
            try:
                layer = self._expand(history[-1], t, target, last)
            except _OutOfWork:
                return None
            history.append(layer)
            for key in layer:
                count = key[0].bit_count()
                if count > best_count:
                    best_count, best_key, best_t = count, key, t + 1
            if self.goal == "completion" and best_count >= k:
                return self._answer(_trace(history, best_t, best_key, n), best_t, best_count)
            if not layer:
                break
        if self.goal == "completion":
            return ExactAnswer(None, None, best_count, self.team)
        if best_count <= self.known:
            # nothing beats the known plan: it is optimal
            return ExactAnswer(None, None, self.known, self.team)
        return self._answer(_trace(history, best_t, best_key, n), None, best_count)

    def _answer(
        self, traced: tuple[list[list[int]], list[Move]], completion: int | None, count: int
    ) -> ExactAnswer:
        """Traced paths, each with its robot of the trial (same kind and first battery, and a
        start it may take)."""
        paths, firsts = traced
        spare = list(self.team)
        robots: list[Robot] = []
        for kind, cell, battery in firsts:
            robot = next(r for r in spare if r.kind == kind and r.battery_j == battery and cell in r.starts)
            spare.remove(robot)
            robots.append(robot)
        return ExactAnswer(paths, completion, count, tuple(robots))

    def _first_layer(self) -> dict[Key, Parent]:
        """Every way the trial's robots can stand at instant 0 (one start each, within the
        launch points' limits), as states."""
        limits = {p.cell: p.max_robots for p in self.instance.launch if p.max_robots is not None}
        # Robots in the field (one start each, their own cell) do not count against a launch limit.
        fixed = [c for r in self.team if r.robot_id is not None for c in r.starts]
        groups: list[list[tuple[int, ...]]] = []
        members: list[tuple[int, float]] = []
        for (kind, starts, battery), same in itertools.groupby(
            sorted(self.team, key=lambda r: (r.kind, r.starts, r.battery_j)),
            key=lambda r: (r.kind, r.starts, r.battery_j),
        ):
            size = len(list(same))
            groups.append(list(itertools.combinations_with_replacement(starts, size)))
            members.append((kind, battery))
        layer: dict[Key, Parent] = {}
        for choice in itertools.product(*groups):
            cells = [c for cs in choice for c in cs]
            if any(cells.count(c) - fixed.count(c) > cap for c, cap in limits.items()):
                continue
            state = tuple(
                sorted(
                    (kind, c, battery)
                    for (kind, battery), cs in zip(members, choice, strict=True)
                    for c in cs
                )
            )
            mask = 0
            for c in (*cells, *self.instance.explored_at_start):
                mask |= 1 << c
            layer[(mask, state)] = None
        return layer

    def _expand(self, layer: dict[Key, Parent], t: int, target: int, last: int) -> dict[Key, Parent]:
        """The next layer: successors that can still reach ``target`` cells by instant ``last``,
        non-dominated. Batteries keep the fixed draw of every transition up to t_N."""
        owed = self.n - 2 - t if self.owes_to_end else 0
        reserve_j = [e.fixed_j * owed - battery_tolerance_j(e) for e in self.energies]
        nxt: dict[Key, Parent] = {}
        fronts: Front = {}
        for key in layer:
            self._count()
            mask, state = key
            options = self._group_options(mask, state, reserve_j, self.n - 2 - t, last - 1 - t)
            for combo, new_mask in self._combinations(mask, options, target):
                self._count()
                perm = tuple(sorted(range(self.robots), key=lambda i: combo[i]))
                new_state = tuple(combo[i] for i in perm)
                batteries = tuple(b for _, _, b in new_state)
                front = fronts.setdefault((new_mask, tuple((q, c) for q, c, _ in new_state)), [])
                if any(_covers(other, batteries) for other in front):
                    continue
                front[:] = [o for o in front if not _covers(batteries, o)]
                front.append(batteries)
                nxt[(new_mask, new_state)] = (key, perm)
        # Keep only states still on their front (a later state may have dominated an earlier one).
        return {
            key: parent
            for key, parent in nxt.items()
            if tuple(b for _, _, b in key[1]) in fronts[(key[0], tuple((q, c) for q, c, _ in key[1]))]
        }

    def _count(self) -> None:
        self.examined += 1
        if self.examined > self.max_states:
            raise _OutOfWork
        if self.examined % _POLL_EVERY == 0 and self.stop.expired():
            raise _OutOfWork

    def _group_options(
        self, mask: int, state: Robots, reserves_j: list[float], remaining: int, useful: int
    ) -> list[list[Option]]:
        """Per group of identical robots (same kind, cell and battery), every multiset of moves
        that keeps each robot able to pay the fixed draw up to t_N."""
        grid = self.instance.grid
        groups: list[list[Option]] = []
        for (kind, cell, battery), same in itertools.groupby(state):
            size = len(list(same))
            energy, reserve_j, cheapest_j = self.energies[kind], reserves_j[kind], self.cheapest_j[kind]
            # (move, its new-cell bit, its capacity) for each affordable move of one robot.
            choices: list[tuple[Move, int, int]] = []
            if battery == POWERED_DOWN:
                groups.append([(((kind, cell, POWERED_DOWN),) * size, 0, 0)])
                continue
            if self.powers_down:
                choices.append(((kind, cell, POWERED_DOWN), 0, 0))
            for j in self.moves[cell]:
                explores = not mask >> j & 1
                cost = energy.transition_j(grid, cell, j, explores)
                gain = 1 << j if explores else 0
                if battery - cost >= reserve_j:
                    left = battery - cost
                    cap = self._capacity(left, reserve_j, useful, cheapest_j)
                    choices.append(((kind, j, left), gain, cap))
            options: list[Option] = []
            for ms in itertools.combinations_with_replacement(choices, size):
                gain = 0
                for _, bit, _ in ms:
                    gain |= bit
                options.append((tuple(m for m, _, _ in ms), gain, sum(cap for _, _, cap in ms)))
            groups.append(options)
        return groups

    @staticmethod
    def _capacity(battery_j: float, reserve_j: float, useful: int, cheapest_j: float) -> int:
        """Most further cells a robot can explore in time: one per transition up to the last
        instant that counts (``useful`` transitions), and no more than the battery left above
        the fixed draw of the remaining transitions pays for (``cheapest_j`` an exploring move)."""
        if cheapest_j <= 0:
            return max(0, useful)
        return max(0, min(useful, int((battery_j - reserve_j) / cheapest_j + _TOL)))

    def _combinations(
        self, mask: int, groups: list[list[Option]], target: int
    ) -> Iterator[tuple[list[Move], int]]:
        """Every choice of one option per group whose counting bound reaches ``target``, in the
        order of the full product (so the kept layer does not depend on the pruning)."""
        if not all(groups):
            return
        # best[i]: the most cells groups i.. can add (new cells + capacity), for partial pruning.
        best = [0] * (len(groups) + 1)
        for i in range(len(groups) - 1, -1, -1):
            best[i] = best[i + 1] + max(gain.bit_count() + cap for _, gain, cap in groups[i])

        def walk(
            i: int, chosen: list[Move], new_mask: int, capacity: int
        ) -> Iterator[tuple[list[Move], int]]:
            if new_mask.bit_count() + capacity + best[i] < target:
                return
            if i == len(groups):
                yield chosen, new_mask
                return
            for moves, gain, cap in groups[i]:
                yield from walk(i + 1, [*chosen, *moves], new_mask | gain, capacity + cap)

        yield from walk(0, [], mask, 0)


def search(
    instance: Instance,
    robots: int | tuple[Robot, ...],
    *,
    goal: str,
    max_states: int = 400_000,
    stop: Stopper | None = None,
    known_coverage: int = 1,
    known_completion: int | None = None,
) -> ExactAnswer | None:
    """``goal`` "completion": reach K cells as early as possible; "coverage": most cells by t_N.

    For "completion", ``known_completion`` is the completion of a plan at hand: only plans that
    complete earlier are searched for (K by instant known_completion - 1, which prunes much
    harder), and when there is none the answer has no paths (the plan at hand is optimal).

    For "coverage", ``known_coverage`` is what a plan at hand already explores (the constructive
    plan): only better states are searched for, and when there is none the answer has no paths
    and ``max_explored == known_coverage`` (the plan at hand is optimal).
    None when the work limit ``max_states`` (states expanded + successor states examined) or the
    deadline of ``stop`` ended the search first."""
    if instance.grid.free_count > 62:
        return None
    horizon = None if known_completion is None else known_completion - 1
    stopper = stop or Stopper()
    team = instance.robots((robots,)) if isinstance(robots, int) else robots
    return _StateSearch(instance, team, goal, max_states, stopper, known_coverage, horizon).run()


def _covers(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Every battery of ``a`` at least that of ``b``."""
    for x, y in zip(a, b, strict=True):  # noqa: SIM110 - a plain loop: all() is slower in this hot spot
        if x < y - _TOL:
            return False
    return True


def _trace(history: list[dict[Key, Parent]], t: int, key: Key, n: int) -> tuple[list[list[int]], list[Move]]:
    """Robot paths from instant 0 to state ``key`` at instant t, then staying until t_N; and
    each path's robot as it stood at instant 0 (kind, cell, battery)."""
    robots = len(key[1])
    paths = [[cell] for _, cell, _ in key[1]]
    index = list(range(robots))  # robot of the final state -> its index in the current state
    current = key
    for layer_t in range(t, 0, -1):
        parent = history[layer_t][current]
        assert parent is not None
        previous, perm = parent
        index = [perm[i] for i in index]
        for r in range(robots):
            paths[r].append(previous[1][index[r]][1])
        current = previous
    firsts = [current[1][index[r]] for r in range(robots)]
    return [list(reversed(p)) + [p[0]] * (n - 1 - t) for p in paths], firsts
