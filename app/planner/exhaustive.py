"""Exact search over joint robot states, for instances small enough to enumerate.

Where the MILP's relaxation is weak (tiny grids whose batteries bind) branch and bound can take
minutes to prove what an enumeration of states proves in a second. A state at instant t is the
explored set and the robots' (cell, battery) pairs, sorted (robots are identical). A state is kept
only if every robot can still pay the fixed draw up to t_N (so it can always finish by staying),
only if the counting bound still lets it reach the goal, and only if no kept state with the same
cells and explored set has every battery at least as full (dominance). Layers are expanded in
time order, so the first layer holding K explored cells gives the minimum completion.

The search gives up (returns None) beyond ``max_states`` states, and the caller falls back to
the MILP.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

from app.planner.instance import Instance

_TOL = 1e-9

Robots = tuple[tuple[int, float], ...]
"""Sorted (cell, battery) pairs."""


@dataclass(frozen=True)
class ExactAnswer:
    paths: list[list[int]] | None
    """An optimal plan (None when the target cannot be met)."""
    completion_epochs: int | None
    max_explored: int
    """The most cells the robots can explore by t_N (when the target cannot be met)."""


def _dominated(batteries: tuple[float, ...], front: list[tuple[float, ...]]) -> bool:
    return any(_covers(other, batteries) for other in front)


Parent = tuple[tuple[int, Robots], tuple[int, ...]] | None
"""The previous state and, for each robot of this state, its index in the previous one."""


def search(
    instance: Instance,
    robots: int,
    *,
    goal: str,
    max_states: int = 400_000,
    time_budget_s: float = 10.0,
) -> ExactAnswer | None:
    """``goal`` "completion": reach K cells as early as possible; "coverage": most cells by t_N."""
    grid = instance.grid
    energy = instance.energy
    n = instance.instants
    k = instance.required_cells
    if grid.free_count > 62:
        return None
    started = time.perf_counter()
    moves = [(c, *grid.neighbours[c]) for c in range(grid.free_count)]
    start_key = (1 << instance.start, tuple((instance.start, energy.battery_j) for _ in range(robots)))
    history: list[dict[tuple[int, Robots], Parent]] = [{start_key: None}]
    best_count, best_key, best_t = 1, start_key, 0
    if goal == "completion" and k <= 1:
        return ExactAnswer(_trace(history, 0, start_key, n), 0, 1)
    total = 1
    # The cheapest exploring move (straight move + sensing), for the per-robot capacity bound.
    cheapest = energy.move_straight_j + min(
        (energy.explore_j[c] for c in range(grid.free_count) if c != instance.start), default=0.0
    )
    for t in range(n - 1):
        reserve = energy.fixed_j * (n - 2 - t) - _TOL
        remaining = n - 2 - t
        reserve_end = reserve
        target = k if goal == "completion" else best_count + 1
        nxt: dict[tuple[int, Robots], Parent] = {}
        fronts: dict[tuple[int, tuple[int, ...]], list[tuple[float, ...]]] = {}
        for key in history[-1]:
            mask, state = key
            groups: list[list[list[tuple[int, float]]]] = []
            last: tuple[int, float] | None = None
            for cell, battery in state:
                if (cell, battery) == last:
                    groups[-1].append(groups[-1][0])
                    continue
                last = (cell, battery)
                choices = []
                for j in moves[cell]:
                    cost = energy.fixed_j + energy.move_j(grid, cell, j)
                    if not mask >> j & 1:
                        cost += energy.explore_j[j]
                    if battery - cost >= reserve:
                        choices.append((j, battery - cost))
                groups.append([choices])
            # Identical robots (same cell, same battery) choose a multiset of moves.
            per_group = [list(itertools.combinations_with_replacement(g[0], len(g))) for g in groups]
            for parts in itertools.product(*per_group):
                combo = [move for part in parts for move in part]
                new_mask = mask
                for j, _ in combo:
                    new_mask |= 1 << j
                count = new_mask.bit_count()
                if count + _capacity(combo, remaining, reserve_end, cheapest) < target:
                    continue
                perm = tuple(sorted(range(robots), key=lambda i: combo[i]))
                new_state = tuple(combo[i] for i in perm)
                batteries = tuple(b for _, b in new_state)
                front = fronts.setdefault((new_mask, tuple(c for c, _ in new_state)), [])
                if _dominated(batteries, front):
                    continue
                front[:] = [o for o in front if not _covers(batteries, o)]
                front.append(batteries)
                nxt[(new_mask, new_state)] = (key, perm)
        layer = {
            key: parent
            for key, parent in nxt.items()
            if tuple(b for _, b in key[1]) in fronts[(key[0], tuple(c for c, _ in key[1]))]
        }
        history.append(layer)
        total += len(layer)
        for state_key in layer:  # only states that survived the dominance filter
            count = state_key[0].bit_count()
            if count > best_count:
                best_count, best_key, best_t = count, state_key, t + 1
        if total > max_states or time.perf_counter() - started > time_budget_s:
            return None
        if goal == "completion" and best_count >= k:
            return ExactAnswer(_trace(history, best_t, best_key, n), best_t, best_count)
        if not layer:
            break
    if goal == "completion":
        return ExactAnswer(None, None, best_count)
    return ExactAnswer(_trace(history, best_t, best_key, n), None, best_count)


def _capacity(combo: list[tuple[int, float]], remaining: int, reserve_j: float, cheapest_j: float) -> int:
    """Most further cells these robots can explore: one per transition each, and no more than
    the battery left above the fixed draw of the remaining transitions pays for."""
    if cheapest_j <= 0:
        return remaining * len(combo)
    return sum(min(remaining, int((battery - reserve_j) / cheapest_j + _TOL)) for _, battery in combo)


def _covers(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all(x >= y - _TOL for x, y in zip(a, b, strict=True))


def _trace(
    history: list[dict[tuple[int, Robots], Parent]], t: int, key: tuple[int, Robots], n: int
) -> list[list[int]]:
    """Robot paths from the start to state ``key`` at instant t, then staying until t_N."""
    robots = len(key[1])
    paths = [[cell] for cell, _ in key[1]]
    index = list(range(robots))  # robot of the final state -> its index in the current state
    current = key
    for layer_t in range(t, 0, -1):
        parent = history[layer_t][current]
        assert parent is not None
        previous, perm = parent
        index = [perm[i] for i in index]
        for r in range(robots):
            paths[r].append(previous[1][index[r]][0])
        current = previous
    return [list(reversed(p)) + [p[0]] * (n - 1 - t) for p in paths]
