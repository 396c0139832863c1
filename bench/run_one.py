"""Run one benchmark case in this process and print one JSON line (peak memory included)."""

from __future__ import annotations

import json
import resource
import sys
import time
from typing import Any

from app.planner import PlannerLimits, PlanningTimeLimit, parse_scenario, plan_mission


def run(scenario: dict[str, Any], formulation: str, trial_limit_s: float, budget_s: float) -> dict[str, Any]:
    data = dict(scenario)
    data["solver"] = {**data.get("solver", {}), "formulation": formulation, "time_limit_s": trial_limit_s}
    parsed = parse_scenario(data)
    started = time.perf_counter()
    limits = PlannerLimits(max_cells=20_000, max_instants=5_000, max_model_binaries=50_000_000)
    result: dict[str, Any] = {"formulation": formulation}
    try:
        plan = plan_mission(parsed, limits=limits, deadline=time.monotonic() + budget_s)
        result.update(
            status=plan.status,
            fleet_size=plan.fleet_size,
            fleet_size_lower_bound=plan.fleet_size_lower_bound,
            proven_minimal=plan.fleet_size_proven_minimal,
            completion_epochs=plan.completion_epochs,
            completion_lower_bound=plan.completion_lower_bound_epochs,
            optimal=plan.optimal,
            explored_fraction=plan.explored_fraction,
            max_explorable_fraction=plan.max_explorable_fraction,
            max_explorable_fraction_upper_bound=plan.max_explorable_fraction_upper_bound,
            cells=plan.grid.free_cells,
            instants=plan.grid.instants,
            trials=[(t.fleet_size, t.outcome) for t in plan.trials if t.outcome != "infeasible_by_bound"],
            time_limit_reached=plan.time_limit_reached,
        )
    except PlanningTimeLimit as exc:
        result.update(
            status="budget",
            trials=[(t.fleet_size, t.outcome) for t in exc.trials if t.outcome != "infeasible_by_bound"],
        )
    result["wall_time_s"] = round(time.perf_counter() - started, 3)
    result["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return result


if __name__ == "__main__":
    args = json.loads(sys.stdin.read())
    out = run(args["scenario"], args["formulation"], args["trial_limit_s"], args["budget_s"])
    sys.stdout.write(json.dumps(out) + "\n")
