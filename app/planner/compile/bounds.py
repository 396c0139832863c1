"""Valid counting bounds on RP(T, R, kappa), used before (and inside) any solve.

- Reach: by 0-based instant t a robot is at most t moves from the start, so explored cells at t
  are at most the number of cells within t moves.
- Time: a robot explores at most one new cell per transition: explored(t) <= 1 + R * t.
- Energy: every robot pays (P_RX + P_idle) * epoch_s on each of the N - 1 transitions (eq. 8 holds
  up to t_N). What is left caps its exploring moves: the k-th exploring move enters a distinct
  cell and costs at least a straight move plus that cell's sensing and transmission, so at most
  m robots' moves are exploring, with m the largest k whose k cheapest such costs fit.
- Transit (all three at once, for R robots). The proof:

  Give every explored cell other than the start one *explorer*: among the robots that entered
  it at the first instant it was entered, the lowest-numbered. Let k_r(t) be the cells robot r
  is the explorer of by instant t, so explored(t) = 1 + sum_r k_r(t), and let f_r be the least
  BFS distance d(c) from the start of a cell c that r is the explorer of (r explores nothing:
  f_r = infinity).

  (a) Before entering its first such cell c (at distance >= f_r), robot r made at least
      d(c) - 1 >= f_r - 1 moves, each into a cell that was not newly explored by r; each of its
      k_r cells is entered by one more move. So r made at least f_r - 1 + k_r(t) moves by t,
      hence k_r(t) <= t - f_r + 1; and over the whole horizon it pays at least
      fixed * (N - 1) + straight * (f_r - 1 + k_r) + (sensing + P_TX of its k_r cells), all at
      distance >= f_r; so k_r <= e(f_r), the largest k for which the k cheapest such cells fit
      in the battery.
  (b) The cells robots are explorers of are distinct. A robot with f_r <= d is the explorer of
      a cell within distance d, so #{r : f_r <= d} <= A(d), the cells at distance 1..d. Sorted,
      the i-th smallest f is at least g_i, the least d with A(d) >= i (infinity when none).
  (c) The robots with f_r >= f explore only cells at distance in [f, t] by t:
      sum_{r: f_r >= f} k_r(t) <= C_t(f), the number of such cells.

  The most sum_r k_r(t) allowed by (a)-(c) does not grow when some f_r grows (its cap shrinks
  and it joins more of the constraints (c)), so it is at most its value at f = g:
  maximise sum_i k_i with 0 <= k_i <= c_i(t) = min(t - g_i + 1, e(g_i)) and, for each f, the
  nested constraints sum_{i: g_i >= f} k_i <= C_t(f). Nested capacities form a polymatroid
  whose rank is the minimum cut,

      U(t) = 1 + min( sum_i c_i(t),  min_{1 <= f <= t} [ C_t(f) + sum_{i: g_i < f} c_i(t) ] ),

  and explored(t) <= U(t). With every g_i = 1 (room near the start for every robot) this is the
  energy bound above; where the cells near the start are few, every further robot pays its
  transit out of its battery and its time.

The bounds are combined per instant: E(0) = 1, E(t) = min(E(t-1) + R, U(t)) (U(t) includes the
reach bound, its f = 1 term).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

from app.planner.compile.energy import battery_tolerance_j
from app.planner.compile.instance import Instance


@dataclass(frozen=True)
class ExplorationBound:
    reach_by_instant: list[int]
    exploring_moves_per_robot: int
    """m of the energy bound (at most N - 1): e(1) of the transit bound."""
    survives_horizon: bool
    """False when the fixed draw alone empties the battery before t_N."""
    at_distance: list[int]
    """Cells at each BFS distance d = 0..N-1 from the start (the start is the one at 0)."""
    energy_caps: dict[int, int]
    """e(f) of the transit bound for each f needed so far (filled by ``_energy_cap``)."""
    _energy_cap: Callable[[int], int]
    _cache: dict[int, list[int]] = field(default_factory=dict)

    def first_distances(self, robots: int) -> list[int | None]:
        """g_1 <= ... <= g_R: the least distance of a cell the i-th robot can be the explorer of
        (None: every cell within the horizon is some earlier robot's)."""
        gs: list[int | None] = []
        d, within = 0, 0
        for i in range(1, robots + 1):
            while within < i and d + 1 < len(self.at_distance):
                d += 1
                within += self.at_distance[d]
            gs.append(d if within >= i else None)
        return gs

    def _caps(self, gs: list[int | None], t: int) -> list[int]:
        """c_i(t) = min(t - g_i + 1, e(g_i)), at least 0."""
        return [0 if g is None or g > t else min(t - g + 1, self._energy_cap(g)) for g in gs]

    def transit_bound(self, robots: int, t: int, gs: list[int | None] | None = None) -> int:
        """U(t) of the module docstring: 1 + the most cells the robots can be explorers of by t
        (``gs``: :meth:`first_distances`, when already known)."""
        if t == 0:
            return 1
        if gs is None:
            gs = self.first_distances(robots)
        caps = self._caps(gs, t)
        reach = self.reach_by_instant
        best = sum(caps)
        # C_t(f) + sum_{g_i < f} c_i(t): between two distinct g values the sum is constant and
        # C_t(f) falls with f, so only f = each g_i <= t, and f = t, need checking.
        below = 0
        candidates = sorted({g for g in gs if g is not None and g <= t} | {t})
        k = 0
        for f in candidates:
            while k < len(gs) and gs[k] is not None and gs[k] < f:  # type: ignore[operator]
                below += caps[k]
                k += 1
            best = min(best, reach[t] - reach[f - 1] + below)
        return 1 + best

    def explored_upper_bounds(self, robots: int) -> list[int]:
        """E(t), an upper bound on cells explored by each 0-based instant t:

        E(0) = 1,  E(t) = min(E(t-1) + R, U(t)),

        U the transit bound of the module docstring (which includes the reach, time and energy
        bounds)."""
        if robots in self._cache:
            return self._cache[robots]
        if not self.survives_horizon:
            bounds = [0] * len(self.reach_by_instant)
        else:
            gs = self.first_distances(robots)
            bounds = [1]
            for t in range(1, len(self.reach_by_instant)):
                bounds.append(min(bounds[-1] + robots, self.transit_bound(robots, t, gs)))
        self._cache[robots] = bounds
        return bounds

    def max_explored(self, robots: int, t: int) -> int:
        """Upper bound on cells explored by 0-based instant t with ``robots`` robots."""
        if not self.survives_horizon:
            return 0
        if robots in self._cache:
            return self._cache[robots][t]
        return min(1 + robots * t, self.transit_bound(robots, t))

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
    tol = battery_tolerance_j(energy)
    budget = energy.battery_j - energy.fixed_j * (n - 1)
    survives = budget >= -tol
    # Cells within the horizon by sensing cost (the straight move is added per cell below).
    by_cost = sorted((energy.explore_j[c], d) for c, d in enumerate(dist) if 0 < d <= n - 1)
    caps: dict[int, int] = {}

    def energy_cap(f: int) -> int:
        """e(f): most cells at distance >= f a robot can be the explorer of, after f - 1 transit
        moves, within the battery left above the fixed draw (and one per transition)."""
        if f not in caps:
            spent = energy.move_straight_j * (f - 1)
            k = 0
            for cost, d in by_cost:
                if k >= n - f or spent + energy.move_straight_j + cost > budget + tol:
                    break
                if d >= f:
                    spent += energy.move_straight_j + cost
                    k += 1
            caps[f] = k
        return caps[f]

    return ExplorationBound(reach, energy_cap(1), survives, at_distance, caps, energy_cap)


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
        f"reach, time, energy and transit: cells within t moves of the start, at most {robots} new "
        "cells per epoch, and robots that must first cross explored cells (paying motion and "
        f"time) allow at most {bound.max_explored(robots, n - 1)} cells by t_N, {k} required"
    )
