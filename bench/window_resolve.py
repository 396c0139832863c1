"""Issue 20's exact re-solve of part of a plan, measured: can the plan's completion come down to
its counting bound when some of its robots are planned again by a MILP, the others fixed?

    python -m bench.window_resolve [--case NAME ...] [--group G] [--plan-budget-s S]

For each case: the planner's plan within ``--plan-budget-s``; then, for T from one epoch before
its completion down to its lower bound, every set of G robots is re-planned by HiGHS over
instants 0..T with the other robots' paths fixed: walks of at most T moves from the start (the
time-expanded arcs of :mod:`bench.cg_bound`), the most cells not explored by the others by T,
each robot's motion plus its sensing and transmission within its battery less the fixed draw
of the horizon (eq. 8 under "trt"). The joint plan is replayed by the planner's own replay (eq.
8 with the true order of first visits); it is kept when it reaches K by T. Writes
``bench/results/window_resolve_g{G}.md``. Tried and dropped (README, "The model").
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time

import highspy
import numpy as np

from app.planner.compile.instance import Instance
from app.planner.compile.solution import Solution
from app.planner.types.limits import PlannerLimits
from bench.probe import INF, Report, add_row, frontier_case, planned, quiet_highs

DEFAULT_CASES = ["t2-12-0pct-centre-c4-err90-R5-wheeled", "t2-18-20pct-corner-c4-err70-R6-quadruped"]


def resolve(
    instance: Instance, moves: int, explored: set[int], robots: int, limit_s: float
) -> tuple[float, list[list[int]]]:
    """The most cells outside ``explored`` that ``robots`` walks of at most ``moves`` moves
    from the start visit, and the walks (held at their last cell up to t_N)."""
    grid, energy, start, dist = instance.grid, instance.energy, instance.start, instance.distance
    usable_j = energy.battery_j - (instance.instants - 1) * energy.fixed_j
    arcs: dict[tuple[int, int, int, int], int] = {}
    for r in range(robots):
        for t in range(1, moves + 1):
            for i in range(grid.free_count):
                if 0 <= dist[i] <= t - 1:
                    for j in [i, *grid.neighbours[i]]:
                        if 0 <= dist[j] <= t:
                            arcs[(r, t, i, j)] = len(arcs)
    new = [c for c in range(grid.free_count) if c not in explored and 0 < dist[c] <= moves]
    seen = {c: len(arcs) + k for k, c in enumerate(new)}
    first = {(r, c): len(arcs) + len(new) * (1 + r) + k for r in range(robots) for k, c in enumerate(new)}
    n = len(arcs) + len(new) * (1 + robots)
    h = quiet_highs()
    h.setOptionValue("time_limit", limit_s)
    h.addVars(n, np.zeros(n), np.ones(n))
    cost = np.zeros(n)
    cost[list(seen.values())] = -1.0
    everything = np.arange(n, dtype=np.int32)
    h.changeColsCost(n, everything, cost)
    h.changeColsIntegrality(n, everything, np.array([highspy.HighsVarType.kInteger] * n))
    leaving: dict[tuple[int, int, int], list[int]] = {}
    entering: dict[tuple[int, int, int], list[int]] = {}
    into: dict[tuple[int, int], list[int]] = {}
    for (r, t, i, j), k in arcs.items():
        leaving.setdefault((r, t, i), []).append(k)
        entering.setdefault((r, t, j), []).append(k)
        if i != j:
            into.setdefault((r, j), []).append(k)
    for r in range(robots):
        out = leaving[(r, 1, start)]
        add_row(h, 1, 1, out, [1.0] * len(out))
        for t in range(1, moves):
            for i in range(grid.free_count):
                a, b = entering.get((r, t, i), []), leaving.get((r, t + 1, i), [])
                if a or b:
                    add_row(h, 0, 0, a + b, [1.0] * len(a) + [-1.0] * len(b))
        for c in new:
            a = into.get((r, c), [])
            add_row(h, -INF, 0, [first[(r, c)], *a], [1.0] + [-1.0] * len(a))
        idx = [k for (q, t, i, j), k in arcs.items() if q == r and i != j]
        val = [energy.move_j(grid, i, j) for (q, t, i, j), k in arcs.items() if q == r and i != j]
        add_row(
            h, -INF, usable_j, idx + [first[(r, c)] for c in new], val + [energy.explore_j[c] for c in new]
        )
    for c in new:
        add_row(h, -INF, 0, [seen[c]] + [first[(r, c)] for r in range(robots)], [1.0] + [-1.0] * robots)
    h.run()
    sol = h.getSolution().col_value
    walks = []
    for r in range(robots):
        walk = [start]
        for t in range(1, moves + 1):
            walk.append(
                next(
                    j
                    for (q, s, i, j), k in arcs.items()
                    if q == r and s == t and i == walk[-1] and sol[k] > 0.5
                )
            )
        walks.append(walk + [walk[-1]] * (instance.instants - len(walk)))
    return -h.getInfo().objective_function_value, walks


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", nargs="*", default=DEFAULT_CASES)
    parser.add_argument("--group", type=int, default=1, help="robots re-planned together")
    parser.add_argument("--plan-budget-s", type=float, default=10.0)
    parser.add_argument("--solve-limit-s", type=float, default=120.0)
    args = parser.parse_args()
    limits = PlannerLimits()
    report = Report(
        "Exact re-solve of part of a plan (issue 20), measured",
        f"`python -m bench.window_resolve --group {args.group}`. Each row: one set of robots re-planned "
        "by HiGHS over instants 0..T, the others fixed; 'short by' the cells it still lacks for K by T; "
        "replay = the planner's replay of the joint plan",
        ["instance", "plan (R, completion, LB)", "T", "robots", "short by", "s", "replay"],
    )
    for prefix in args.case:
        probed = frontier_case(prefix, limits)
        instance = probed.instance
        plan, best = planned(probed, limits, args.plan_budget_s)
        assert plan.completion_lower_bound_epochs is not None
        team = best.robots
        head = f"{len(team)}, {best.completion_epochs}, {plan.completion_lower_bound_epochs}"
        for moves in range(best.completion_epochs - 1, plan.completion_lower_bound_epochs - 1, -1):
            gained = False
            for group in itertools.combinations(range(len(team)), args.group):
                explored = {c for r, p in enumerate(best.paths) if r not in group for c in p[: moves + 1]}
                clock = time.perf_counter()
                got, walks = resolve(instance, moves, explored, args.group, args.solve_limit_s)
                paths = [list(p) for p in best.paths]
                for r, walk in zip(group, walks, strict=True):
                    paths[r] = walk
                joint = Solution.replayed(instance, paths, team)
                ok = joint.battery_ok and joint.replay.explored_by_instant[moves] >= instance.required_cells
                short = instance.required_cells - len(explored) - round(got)
                verdict = (
                    "reaches K by T" if ok else ("battery fails" if not joint.battery_ok else "short of K")
                )
                seconds = time.perf_counter() - clock
                report.row(probed.case.name, head, moves, list(group), short, f"{seconds:.1f}", verdict)
                if ok:
                    best, gained = joint, True
                    break
            if not gained:
                break
    report.write(f"window_resolve_g{args.group}.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
