"""Issue 20's time-window re-solve, measured: the plan's paths fixed up to instant t1, every
robot planned again after it by the exact RP model (eqs. 1-9, :mod:`app.planner.exact.robot_model`,
without symmetry breaking, HiGHS without presolve, as :mod:`app.planner.exact.region` does for
robots). Does the completion come down to its counting bound?

    python -m bench.tail_resolve [--case NAME] [--from T1 ...] [--plan-budget-s S]

Writes ``bench/results/tail_resolve.md``. Tried and dropped (README, "The model").
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

from app.planner.compile.bounds import exploration_bound
from app.planner.compile.solution import Solution
from app.planner.exact.region import PinnedModel
from app.planner.exact.solver import SolveOptions, solve
from app.planner.types.limits import PlannerLimits
from app.planner.types.stopping import Stopper
from bench.probe import Report, frontier_case, planned


def _after(t1: int) -> Callable[[int, int], bool]:
    """Every robot free after instant t1."""
    return lambda _robot, instant: instant > t1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", default="t2-12-0pct-centre-c4-err90-R5-wheeled")
    parser.add_argument("--from", dest="starts", type=int, nargs="*", default=[14, 10, 7, 4])
    parser.add_argument("--plan-budget-s", type=float, default=10.0)
    parser.add_argument("--solve-limit-s", type=float, default=300.0)
    args = parser.parse_args()
    limits = PlannerLimits()
    probed = frontier_case(args.case, limits)
    plan, start = planned(probed, limits, args.plan_budget_s)
    instance, team = probed.instance, start.robots
    pinned = PinnedModel(instance, team, exploration_bound(instance), Stopper())
    report = Report(
        "Time-window re-solve (issue 20), measured",
        f"`python -m bench.tail_resolve`, {probed.case.name}: the planner's plan ({len(team)} robots, "
        f"{start.completion_epochs} epochs, lower bound {plan.completion_lower_bound_epochs}) fixed up "
        "to instant t1, every robot free after it",
        ["t1", "status", "completion", "bound", "s"],
    )
    for t1 in args.starts:
        pinned.pin(start.paths, _after(t1))
        clock = time.perf_counter()
        options = SolveOptions(args.solve_limit_s, 0.0, 1, None, presolve=False)
        outcome = solve(pinned.model, options, 0.0, warm_start=True)
        after = Solution.replayed(instance, pinned.paths(), team)
        seconds = time.perf_counter() - clock
        stats = outcome.stats
        report.row(t1, stats.status, after.completion_epochs, stats.best_bound, f"{seconds:.1f}")
    report.write("tail_resolve.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
