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
from pathlib import Path

from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import build_instance
from app.planner.compile.solution import Solution
from app.planner.exact.robot_model import build_model, robot_paths, set_start_values
from app.planner.exact.solver import SolveOptions, solve
from app.planner.fleet.search import plan_mission
from app.planner.types.limits import PlannerLimits
from app.planner.types.scenario import parse_scenario
from bench.frontier_cases import cases

RESULTS = Path(__file__).resolve().parent / "results"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", default="t2-12-0pct-centre-c4-err90-R5-wheeled")
    parser.add_argument("--from", dest="starts", type=int, nargs="*", default=[14, 10, 7, 4])
    parser.add_argument("--plan-budget-s", type=float, default=10.0)
    parser.add_argument("--solve-limit-s", type=float, default=300.0)
    args = parser.parse_args()
    limits = PlannerLimits()
    case = next(c for c in cases() if c.name.startswith(args.case))
    scenario = parse_scenario(case.scenario, limits)
    instance = build_instance(scenario, limits=limits)
    plan = plan_mission(scenario, limits=limits, deadline=time.monotonic() + args.plan_budget_s)
    team = instance.robots((len(plan.robots),))
    paths = [[instance.grid.index[(p.col, p.row)] for p in robot.path] for robot in plan.robots]
    start = Solution.replayed(instance, paths, team)
    model = build_model(instance, team, exploration_bound(instance), "completion", symmetry=False)
    fixed_l = {k for k in model.L_INDEX if model.l[k].fixed}
    fixed_x = {k for k in model.X_INDEX if model.x[k].fixed}
    lines = [
        "# Time-window re-solve (issue 20), measured",
        "",
        f"`python -m bench.tail_resolve` ({time.strftime('%Y-%m-%d %H:%M')}, 2 cores), {case.name}: the "
        f"planner's plan ({len(team)} robots, {start.completion_epochs} epochs, lower bound "
        f"{plan.completion_lower_bound_epochs}) fixed up to instant t1, every robot free after it.",
        "",
        "| t1 | status | completion | bound | s |",
        "|---|---|---|---|---|",
    ]
    for t1 in args.starts:
        for k in model.L_INDEX:
            if k not in fixed_l:
                model.l[k].unfix()
        for k in model.X_INDEX:
            if k not in fixed_x:
                model.x[k].unfix()
        set_start_values(model, instance, start.paths, team)
        for k in model.L_INDEX:
            if k[1] <= t1:
                model.l[k].fix()
        for k in model.X_INDEX:
            if k[1] < t1:
                model.x[k].fix()
        clock = time.perf_counter()
        options = SolveOptions(args.solve_limit_s, 0.0, 1, None, presolve=False)
        outcome = solve(model, options, 0.0, warm_start=True)
        after = Solution.replayed(instance, robot_paths(model, len(team), instance.instants), team)
        row = (
            f"| {t1} | {outcome.stats.status} | {after.completion_epochs} | {outcome.stats.best_bound} | "
            f"{time.perf_counter() - clock:.1f} |"
        )
        print(row, flush=True)
        lines.append(row)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "tail_resolve.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
