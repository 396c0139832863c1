"""Issue 20's column-generation bound, measured: does the LP over single-robot walks prove more
than the counting bounds on the frontier's T2 completions?

    python -m bench.cg_bound [--case NAME:R:T ...] [--pricing-limit-s S]

Writes ``bench/results/cg_bound.md``. Tried as a stage of the planner and dropped (README, "The
model"): on every case measured the LP reaches K at the counting bound's instant, so it proves
nothing the bounds do not, and its pricing alone takes 1-10 s a column.

**The model.** One robot kind, one launch cell s, the paper's energy horizon ("trt"). For a
fleet of R robots and an instant T, the master LP is

    max sum_c y_c   s.t.   y_c <= sum_p a[c, p] lambda_p   (every free cell c),
                           y_s <= 1,   sum_p lambda_p <= R,   0 <= y <= 1,   lambda >= 0,

over columns p = (W, C): a walk W of at most T moves from s (no waits) and a set C of the cells
of W other than s, with ``a[c, p] = 1`` for c in C, and for s in every column; a walk is a
column when its motion energy plus the sensing and transmission energy of the cells of C fits in
the battery less the fixed draw of the whole horizon, ``(N - 1) (P_RX + P_idle) epoch_s``.

**Why it is a bound.** Take any plan of R robots that explores K cells by instant T (eq. 1
reached by T). Give each robot the column of its path up to T with the waits removed (the same
cells in the same order, at most T moves, the same motion energy) and, as C, the cells it
explores first (entering them unexplored). By eq. 8 its battery paid the fixed draw to t_N, its
motion, and sensing plus transmission for exactly those cells, so the column's energy fits. The
sets C of the robots are disjoint, and with s they cover every cell explored by T. So lambda = 1
on the R columns and y = 1 on the explored cells is feasible for the master with objective at
least K. If the LP optimum is below K, no plan of R robots reaches K by T: completion > T.

**Column generation.** With duals pi_c >= 0 of the cover rows and mu >= 0 of the fleet row, a
column improves when ``sum_{c in C} pi_c > mu``. Pricing is solved exactly as a MILP by HiGHS
(arcs of the time-expanded grid, staying allowed, a binary per cell with pi_c > 0 that may be
counted only if the walk enters it, the energy row); its dual bound ``u`` gives at every
iteration the Lagrangian bound ``LP <= RMP + R max(0, u - mu)``, valid before convergence. The
loop stops when that bound falls below K (completion > T proven), when the restricted master
already reaches K (nothing to prove), or at convergence.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass

import highspy
import numpy as np

from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import Instance
from app.planner.types.limits import PlannerLimits
from bench.probe import INF, Report, add_row, frontier_case, quiet_highs

TOL = 1e-6
DEFAULT_CASES = [
    "t2-06-20pct-centre-c8-err70-R11-m6:10:6",
    "t2-08-0pct-centre-c4-err90-R8-m12:8:12",
    "t2-19-30pct-corner-c8-err70-R4-quadruped:3:16",
]
"""NAME:R:T: the T2 rows whose completion the planner leaves above its counting bound, at the
fleet the planner proves minimal and the bound's instant."""


@dataclass
class Priced:
    value: float
    """The best column's sum of pi over C."""
    upper: float
    """HiGHS's dual bound on it (the column value no column exceeds)."""
    cells: list[int]


def price(instance: Instance, moves: int, pi: list[float], usable_j: float, limit_s: float) -> Priced:
    """The column of largest ``sum pi`` over walks of at most ``moves`` moves from the start."""
    grid, energy, start, dist = instance.grid, instance.energy, instance.start, instance.distance
    arcs: dict[tuple[int, int, int], int] = {}
    for t in range(1, moves + 1):
        for i in range(grid.free_count):
            if 0 <= dist[i] <= t - 1:
                for j in [i, *grid.neighbours[i]]:
                    if 0 <= dist[j] <= t:
                        arcs[(t, i, j)] = len(arcs)
    counted = {
        c: len(arcs) + k
        for k, c in enumerate(
            c for c in range(grid.free_count) if c != start and pi[c] > TOL and 0 < dist[c] <= moves
        )
    }
    n = len(arcs) + len(counted)
    h = quiet_highs()
    h.setOptionValue("time_limit", limit_s)
    h.setOptionValue("mip_rel_gap", 1e-9)
    h.addVars(n, np.zeros(n), np.ones(n))
    cost = np.zeros(n)
    for c, k in counted.items():
        cost[k] = -pi[c]
    everything = np.arange(n, dtype=np.int32)
    h.changeColsCost(n, everything, cost)
    h.changeColsIntegrality(n, everything, np.array([highspy.HighsVarType.kInteger] * n))
    leaving: dict[tuple[int, int], list[int]] = {}
    entering: dict[tuple[int, int], list[int]] = {}
    into: dict[int, list[int]] = {}
    for (t, i, j), k in arcs.items():
        leaving.setdefault((t, i), []).append(k)
        entering.setdefault((t, j), []).append(k)
        if i != j:
            into.setdefault(j, []).append(k)
    first = leaving[(1, start)]
    add_row(h, 1, 1, first, [1.0] * len(first))
    for t in range(1, moves):
        for i in range(grid.free_count):
            a, b = entering.get((t, i), []), leaving.get((t + 1, i), [])
            if a or b:
                add_row(h, 0, 0, a + b, [1.0] * len(a) + [-1.0] * len(b))
    for c, k in counted.items():
        a = into.get(c, [])
        add_row(h, -INF, 0, [k, *a], [1.0] + [-1.0] * len(a))
    idx = [k for (t, i, j), k in arcs.items() if i != j]
    val = [energy.move_j(grid, i, j) for (t, i, j), k in arcs.items() if i != j]
    idx += list(counted.values())
    val += [energy.explore_j[c] for c in counted]
    add_row(h, -INF, usable_j, idx, val)
    h.run()
    info = h.getInfo()
    sol = h.getSolution().col_value
    return Priced(
        -info.objective_function_value, -info.mip_dual_bound, [c for c, k in counted.items() if sol[k] > 0.5]
    )


@dataclass
class Outcome:
    rmp: float
    lagrangian: float
    verdict: str
    columns: int
    seconds: float


def coverage_bound(
    instance: Instance, robots: int, moves: int, pricing_limit_s: float, max_columns: int = 400
) -> Outcome:
    """Column generation on the master LP of this module's docstring."""
    free, start, k = instance.grid.free_count, instance.start, instance.required_cells
    energy = instance.energy
    usable_j = energy.battery_j - (instance.instants - 1) * energy.fixed_j
    master = quiet_highs()
    master.addVars(free, np.zeros(free), np.ones(free))
    master.changeColsCost(free, np.arange(free, dtype=np.int32), -np.ones(free))
    for c in range(free):
        add_row(master, -INF, 1.0 if c == start else 0.0, [c], [1.0])
    fleet_row = free
    add_row(master, -INF, float(robots), [], [])
    clock = time.perf_counter()
    best = math.inf
    for columns in range(max_columns):
        master.run()
        rmp = -master.getInfo().objective_function_value
        duals = master.getSolution().row_dual
        pi, mu = [-duals[c] for c in range(free)], -duals[fleet_row]
        priced = price(instance, moves, pi, usable_j, pricing_limit_s)
        best = min(best, rmp + robots * max(0.0, priced.upper - mu))
        seconds = time.perf_counter() - clock
        if rmp >= k - TOL:
            return Outcome(rmp, best, "the restricted master reaches K: nothing proven", columns, seconds)
        if best < k - TOL:
            return Outcome(rmp, best, f"below K: completion > {moves} proven", columns, seconds)
        if priced.value - mu <= TOL and priced.upper - mu <= TOL:
            return Outcome(rmp, best, "converged at or above K: nothing proven", columns, seconds)
        rows = [*priced.cells, fleet_row]
        master.addCol(
            0.0,
            0.0,
            INF,
            len(rows),
            np.array(rows, dtype=np.int32),
            np.array([-1.0] * len(priced.cells) + [1.0]),
        )
    return Outcome(rmp, best, "column limit", max_columns, time.perf_counter() - clock)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", nargs="*", default=DEFAULT_CASES, help="NAME:R:T (instance name prefix)")
    parser.add_argument("--pricing-limit-s", type=float, default=60.0)
    args = parser.parse_args()
    limits = PlannerLimits()
    report = Report(
        "Column-generation bound (issue 20), measured",
        "`python -m bench.cg_bound`: the LP of the docstring of `bench/cg_bound.py` at fleet R and "
        "instant T; K the cells to explore; counting LB the planner's bound on completion at R",
        ["instance", "R", "T", "K", "counting LB", "RMP", "Lagrangian bound", "columns", "s", "verdict"],
    )
    for spec in args.case:
        prefix, robots, moves = spec.rsplit(":", 2)
        probed = frontier_case(prefix, limits)
        instance = probed.instance
        counting = exploration_bound(instance).completion_lower_bound(int(robots), instance.required_cells)
        out = coverage_bound(instance, int(robots), int(moves), args.pricing_limit_s)
        report.row(
            probed.case.name,
            robots,
            moves,
            instance.required_cells,
            counting,
            f"{out.rmp:.2f}",
            f"{out.lagrangian:.2f}",
            out.columns,
            f"{out.seconds:.1f}",
            out.verdict,
        )
    report.write("cg_bound.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
