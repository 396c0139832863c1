"""Mixed fleets from two launch points (issue 10): the composition search on a 50 x 50-cell area.

Every case is the same 500 x 500 m area of 10 m cells with 10% of the cells blocked (seed 9500),
wheeled and quadruped robots at 1 m/s, and two launch points in opposite corners (the north-east
one takes at most 3 robots). Cases vary ERR, TRT, how many robots of each type there are and the
objective. Each case runs in a fresh process with a 120 s deadline; the results are written to
``bench/results/mixed_fleets.md`` and ``.json``.

    PYTHONPATH=. python -m bench.mixed_fleets
"""

from __future__ import annotations

import json
import platform
import random
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"
DEADLINE_S = 120.0


@dataclass(frozen=True)
class Case:
    name: str
    exploration_rate: float
    trt_s: float
    wheeled: int
    quadruped: int
    objective: str
    wheeled_cost: float = 1.0
    quadruped_cost: float = 3.0


CASES = [
    Case("err50-trt1800-w5q6-robots", 0.5, 1800, 5, 6, "robots"),
    Case("err50-trt1800-w5q6-cost", 0.5, 1800, 5, 6, "cost"),
    Case("err60-trt2400-w5q6-robots", 0.6, 2400, 5, 6, "robots"),
    Case("err70-trt1800-w10q6-robots", 0.7, 1800, 10, 6, "robots"),
    Case("err70-trt1800-w10q6-cost-dear-wheels", 0.7, 1800, 10, 6, "cost", 4.0, 3.0),
    Case("err70-trt1800-w5q6-robots", 0.7, 1800, 5, 6, "robots"),
]


def scenario(case: Case) -> dict[str, Any]:
    rng = random.Random(9_500)
    corners = ((0, 0), (49, 49))
    blocked = [[c, r] for r in range(50) for c in range(50) if (c, r) not in corners and rng.random() < 0.1]
    return {
        "name": case.name,
        "area": {"width_m": 500, "height_m": 500},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "launch_points": [
            {"name": "south-west gate", "x_m": 5, "y_m": 5},
            {"name": "north-east road", "x_m": 495, "y_m": 495, "max_robots": 3},
        ],
        "blocked_cells": blocked,
        "exploration_rate": case.exploration_rate,
        "target_response_time_s": case.trt_s,
        "fleet": {
            "mix": [
                {"profile": "wheeled", "available": case.wheeled, "cost": case.wheeled_cost},
                {"profile": "quadruped", "available": case.quadruped, "cost": case.quadruped_cost},
            ],
            "objective": case.objective,
        },
    }


def run_case(doc: dict[str, Any]) -> dict[str, Any]:
    """In this process: plan ``doc`` and describe the answer (the child's side)."""
    from app.planner import parse_scenario, plan_mission

    usage = resource.getrusage(resource.RUSAGE_SELF)
    started = time.perf_counter()
    plan = plan_mission(parse_scenario(doc), deadline=time.monotonic() + DEADLINE_S)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (after.ru_utime - usage.ru_utime) + (after.ru_stime - usage.ru_stime)
    return {
        "status": plan.status,
        "fleet_size": plan.fleet_size,
        "proven_first": plan.fleet_size_proven_minimal,
        "composition": [(c.profile, c.count) for c in plan.composition or []],
        "total_cost": plan.total_cost,
        "completion_epochs": plan.completion_epochs,
        "completion_lower_bound": plan.completion_lower_bound_epochs,
        "launch_points": [(p.name, p.robots) for p in plan.launch_points or []],
        "trials": len(plan.trials),
        "solved_trials": sum(1 for t in plan.trials if t.outcome != "infeasible_by_bound"),
        "explored_fraction": plan.explored_fraction,
        "max_explorable_fraction_upper_bound": plan.max_explorable_fraction_upper_bound,
        "cpu_s": round(cpu, 2),
        "wall_s": round(wall, 2),
        "peak_rss_mb": round(after.ru_maxrss / 1024, 1),
        "message": plan.message,
    }


def _row(case: Case, r: dict[str, Any]) -> str:
    comp = ", ".join(f"{n} {p}" for p, n in r["composition"]) or "-"
    lb = r["completion_lower_bound"]
    gap = "-"
    if r["completion_epochs"] is not None and lb:
        gap = f"{100 * (r['completion_epochs'] - lb) / lb:.1f}"
    return (
        f"| {case.name} | {case.objective} | {case.wheeled} x {case.wheeled_cost:g} / {case.quadruped} x "
        f"{case.quadruped_cost:g} | {r['status']} | {r['fleet_size'] or '-'} | {comp} "
        f"| {r['total_cost'] or '-'} "
        f"| {'yes' if r['proven_first'] else 'no'} | {r['completion_epochs'] or '-'} | {lb or '-'} | {gap} "
        f"| {', '.join(f'{n}: {k}' for n, k in r['launch_points'])} | {r['trials']} ({r['solved_trials']}) "
        f"| {r['cpu_s']} | {r['wall_s']} | {r['peak_rss_mb']} |"
    )


def main() -> None:
    rows: list[tuple[Case, dict[str, Any]]] = []
    for case in CASES:
        child = subprocess.run(
            [sys.executable, "-m", "bench.mixed_fleets", "--child"],
            input=json.dumps(scenario(case)),
            capture_output=True,
            text=True,
            check=True,
        )
        result = json.loads(child.stdout.strip().splitlines()[-1])
        rows.append((case, result))
        print(case.name, result["status"], result["composition"], result["cpu_s"], flush=True)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    lines = [
        "# Mixed fleets from two launch points (issue 10)",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}; commit {commit}; written "
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}. `PYTHONPATH=. python -m bench.mixed_fleets`.",
        "",
        "500 x 500 m at 10 m cells, 10% blocked (2,254 free cells), wheeled and quadruped robots at 1 m/s, "
        "launch points in the south-west corner and the north-east corner (at most 3 robots there). "
        f"Each case in a fresh process, default limits, a {DEADLINE_S:g} s deadline; CPU = user + system "
        "of the planning call. 'first' = the composition is proven first in the objective's order "
        "(every composition before it ruled out); 'trials' = compositions decided (those that needed "
        "more than the counting bounds).",
        "",
        "| case | objective | available x cost (wheeled / quadruped) | status | robots | composition | cost "
        "| first | completion | compl. LB | gap % | starts | trials (solved) | CPU s | wall s | RSS MB |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        *(_row(case, r) for case, r in rows),
        "",
        "Messages:",
        "",
        *(f"- {case.name}: {r['message']}" for case, r in rows),
        "",
    ]
    (RESULTS / "mixed_fleets.md").write_text("\n".join(lines))
    (RESULTS / "mixed_fleets.json").write_text(
        json.dumps([{"case": c.name, **r} for c, r in rows], indent=1) + "\n"
    )
    print("wrote", RESULTS / "mixed_fleets.md")


if __name__ == "__main__":
    if sys.argv[1:] == ["--child"]:
        sys.stdout.write(json.dumps(run_case(json.loads(sys.stdin.read()))) + "\n")
    else:
        main()
