"""Valid counting bounds on RP(T, R, kappa), used before (and inside) any solve.

- Reach: by 0-based instant t a robot is at most t moves from the start, so explored cells at t
  are at most the number of cells within t moves.
- Time: a robot explores at most one new cell per transition: explored(t) <= 1 + R * t.
- Energy: every robot pays (P_RX + P_idle) * epoch_s on each of the N - 1 transitions (eq. 8 holds
  up to t_N). What is left caps its exploring moves: the k-th exploring move enters a distinct
  cell and costs at least a straight move plus that cell's sensing and transmission, so at most
  m robots' moves are exploring, with m the largest k whose k cheapest such costs fit.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from app.planner.compile.instance import Instance

_REL_TOL = 1e-9


@dataclass(frozen=True)
class ExplorationBound:
    reach_by_instant: list[int]
    exploring_moves_per_robot: int
    """m of the energy bound (at most N - 1)."""
    survives_horizon: bool
    """False when the fixed draw alone empties the battery before t_N."""

    def explored_upper_bounds(self, robots: int) -> list[int]:
        """E(t), an upper bound on cells explored by each 0-based instant t:

        E(0) = 1,  E(t) = min(reach(t), E(t-1) + R, 1 + R min(t, m)).

        Each transition adds at most one cell per robot, every explored cell is within reach,
        and each robot explores at most m cells in all."""
        if not self.survives_horizon:
            return [0] * len(self.reach_by_instant)
        m = self.exploring_moves_per_robot
        bounds = [1]
        for t in range(1, len(self.reach_by_instant)):
            bounds.append(min(self.reach_by_instant[t], bounds[-1] + robots, 1 + robots * min(t, m)))
        return bounds

    def max_explored(self, robots: int, t: int) -> int:
        """Upper bound on cells explored by 0-based instant t with ``robots`` robots."""
        return self.explored_upper_bounds(robots)[t]

    def completion_lower_bound(self, robots: int, required: int) -> int | None:
        """Smallest t (epochs) at which ``required`` cells might be explored; None if never."""
        for t, bound in enumerate(self.explored_upper_bounds(robots)):
            if bound >= required:
                return t
        return None


def exploration_bound(instance: Instance) -> ExplorationBound:
    n = instance.instants
    dist = instance.distance
    at_distance = [0] * n
    for d in dist:
        if 0 <= d < n:
            at_distance[d] += 1
    reach = list(itertools.accumulate(at_distance))
    energy = instance.energy
    budget = energy.battery_j - energy.fixed_j * (n - 1)
    survives = budget >= -_REL_TOL * energy.battery_j
    costs = sorted(energy.move_straight_j + energy.explore_j[c] for c, d in enumerate(dist) if 0 < d <= n - 1)
    moves = 0
    spent = 0.0
    for cost in costs[: max(0, n - 1)]:
        if spent + cost > budget + _REL_TOL * energy.battery_j:
            break
        spent += cost
        moves += 1
    return ExplorationBound(reach, moves, survives)


def describe_infeasibility(bound: ExplorationBound, instance: Instance, robots: int) -> str:
    """Why ``robots`` robots cannot explore K cells by t_N, in words with the numbers."""
    n, k = instance.instants, instance.required_cells
    if not bound.survives_horizon:
        e = instance.energy
        return (
            f"energy: the fixed draw {e.fixed_j:g} J x {n - 1} transitions exceeds the battery "
            f"{e.battery_j:g} J"
        )
    if bound.reach_by_instant[n - 1] < k:
        return (
            f"reach: only {bound.reach_by_instant[n - 1]} cells are within {n - 1} moves of the "
            f"start, {k} required"
        )
    if 1 + robots * (n - 1) < k:
        return f"time: at most 1 + {robots} x {n - 1} = {1 + robots * (n - 1)} cells by t_N, {k} required"
    m = bound.exploring_moves_per_robot
    if 1 + robots * m < k:
        return (
            f"energy: each robot can afford at most {m} exploring moves, so at most "
            f"1 + {robots} x {m} = {1 + robots * m} cells, {k} required"
        )
    return (
        f"reach and time: cells within t moves of the start, plus at most {robots} new cells per "
        f"epoch, allow at most {bound.max_explored(robots, n - 1)} cells by t_N, {k} required"
    )
