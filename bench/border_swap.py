"""Issue 20's "swap cells across territory borders", measured as a chained re-routing move.

    python -m bench.border_swap [--work UNITS] [--seeds N]

A move of :mod:`app.planner.heuristics.improve` re-routes one robot r from an instant t0 (the
others fixed); in half of the moves r may take over cells it reaches before their owner does.
The chained move adds the other half of a swap: after such a take-over, the robot q that lost
most first explorations to r is re-routed too, from the instant before its first loss, so it can
take the cells r left behind (or others) instead. The joint plan is replayed and kept under the
same rules as a single move (``plan_score``: K reached, then the earlier completion; else more
cells explored), so the two searches differ only in the move.

Each case is a tight fleet of the frontier (``bench/frontier_cases.py``): the fleet one robot
below the planner's answer, whose constructive plan misses K. Both searches start from the same
constructive plan, with the same work limit and seeds and no stall limit; the table gives the
cells still missing to K (lower is better) and the CPU seconds. Written to
``bench/results/border_swap.md``.
"""

from __future__ import annotations

import argparse
import random
import time

from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import Solution
from app.planner.heuristics.greedy import construct
from app.planner.heuristics.improve import _NEVER, _owed_instants, _reroute, _start_instant, plan_score
from app.planner.types.limits import PlannerLimits
from bench.probe import Report, frontier_case

CASES = (("t4-0", 19), ("t4-4", 12), ("t3-4", 16), ("t3-7", 13))
"""(frontier case, fleet size): one robot below each case's answer in bench/results/frontier.md."""


def border_loser(
    instance: Instance, old: list[list[int]], new: list[list[int]], r: int
) -> tuple[int, int] | None:
    """The robot that lost most first explorations to r's re-routing (cells it entered first in
    ``old`` and r enters earlier in ``new``), and the instant before its first loss; None when r
    took over no cell."""
    first_new: dict[int, int] = {}
    for t, c in enumerate(new[r]):
        first_new.setdefault(c, t)
    owner: dict[int, tuple[int, int]] = {}
    for q, path in enumerate(old):
        for t, c in enumerate(path):
            if c not in owner or owner[c][0] > t:
                owner[c] = (t, q)
    lost: dict[int, list[int]] = {}
    for c, (t, q) in owner.items():
        if q != r and first_new.get(c, _NEVER) < t and c not in instance.explored_at_start:
            lost.setdefault(q, []).append(t)
    if not lost:
        return None
    q = max(lost, key=lambda k: (len(lost[k]), -k))
    return q, max(0, min(lost[q]) - 1)


def search(
    instance: Instance, team: tuple[Robot, ...], paths: list[list[int]], seed: int, max_work: int, chain: bool
) -> tuple[Solution, int]:
    """improve()'s loop (no stall, no lower bound) with or without the chained move; the best plan
    and the moves made."""
    best = Solution.replayed(instance, paths, team)
    score = plan_score(instance, best)
    rng = random.Random(seed)
    transitions = len(team) * (instance.instants - 1)
    work = moves = 0
    while work < max_work and score[0] == 0:
        r = rng.randrange(len(team))
        t0 = _start_instant(rng, best.paths[r], instance.instants)
        take_over = rng.random() < 0.5
        owed = _owed_instants(instance, best)
        candidate, used = _reroute(instance, team, best.paths, r, t0, take_over, rng, owed)
        if chain and take_over:
            loser = border_loser(instance, best.paths, candidate, r)
            if loser is not None:
                q, t_lost = loser
                candidate, more = _reroute(
                    instance, team, candidate, q, t_lost, rng.random() < 0.5, rng, owed
                )
                used += more
        work += used + transitions
        moves += 1
        solution = Solution.replayed(instance, candidate, team)
        if solution.battery_ok and plan_score(instance, solution) >= score:
            best, score = solution, plan_score(instance, solution)
    return best, moves


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=int, default=30_000_000)
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args()
    limits = PlannerLimits()
    report = Report(
        "Chained re-routing (border swap) against single re-routings",
        f"Cells short of K after {args.work:,} work units from the constructive plan, per seed; "
        "`python -m bench.border_swap`",
        ["case", "robots", "K", "constructive", "move", "short of K (per seed)", "moves", "CPU s"],
    )
    for prefix, size in CASES:
        probed = frontier_case(prefix, limits)
        instance = probed.instance
        team = instance.robots((size,))
        built = construct(
            instance, team, seed=0, max_restarts=limits.construct_restarts, max_work=limits.construct_work
        )
        start = Solution.replayed(instance, built.paths, team).replay.explored_by_instant[-1]
        for chain in (False, True):
            shorts, moves, clock = [], [], time.process_time()
            for seed in range(args.seeds):
                best, made = search(instance, team, built.paths, seed, args.work, chain)
                shorts.append(instance.required_cells - best.replay.explored_by_instant[-1])
                moves.append(made)
            cpu = (time.process_time() - clock) / args.seeds
            move = "chained" if chain else "single"
            report.row(
                probed.case.name, size, instance.required_cells, start, move,
                ", ".join(map(str, shorts)), ", ".join(map(str, moves)), f"{cpu:.1f}",
            )  # fmt: skip
    report.write("border_swap.md")


if __name__ == "__main__":
    main()
