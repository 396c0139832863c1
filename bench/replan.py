"""Replanning after losing a robot half-way (issue 10), on 50 x 50 cells.

The parent is a 500 x 500 m area of 10 m cells with 10% blocked (seed 9500), wheeled robots at
1 m/s, ERR 0.7, TRT 3000 s, from two launch points. Half-way through its horizon one robot is
lost; the others report where the plan has them, with the plan's batteries, the explored cells as
planned. Three replans: without reinforcements, with them, and with every robot still there (the
plan's own continuation, which must keep its completion). Each in a fresh process (parent and
replans in one), deadline 120 s each; results in ``bench/results/replan.md`` and ``.json``.

    PYTHONPATH=. python -m bench.replan
"""

from __future__ import annotations

import json
import platform
import random
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"
DEADLINE_S = 120.0


def scenario() -> dict[str, Any]:
    rng = random.Random(9_500)
    corners = ((0, 0), (49, 49))
    blocked = [[c, r] for r in range(50) for c in range(50) if (c, r) not in corners and rng.random() < 0.1]
    return {
        "name": "replan-50x50-wheeled",
        "area": {"width_m": 500, "height_m": 500},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "launch_points": [
            {"name": "south-west gate", "x_m": 5, "y_m": 5},
            {"name": "north-east road", "x_m": 495, "y_m": 495},
        ],
        "blocked_cells": blocked,
        "exploration_rate": 0.7,
        "target_response_time_s": 3000,
        "fleet": {"profile": "wheeled", "available": 12},
    }


def _report(parent: Any, lose: int | None, reinforcements: bool) -> dict[str, Any]:
    k = (parent.grid.instants - 1) // 2
    robots = []
    for robot in parent.robots:
        if robot.robot_id == lose:
            robots.append({"robot_id": robot.robot_id, "status": "lost"})
            continue
        p = robot.path[k]
        robots.append(
            {
                "robot_id": robot.robot_id,
                "status": "active",
                "x_m": p.x_m,
                "y_m": p.y_m,
                "battery_j": robot.battery_j[k],
            }
        )
    return {
        "elapsed_s": k * parent.grid.epoch_s,
        "robots": robots,
        "explored_cells": "as_planned",
        "reinforcements": reinforcements,
    }


def _timed(call: Any) -> tuple[Any, float, float]:
    before = resource.getrusage(resource.RUSAGE_SELF)
    started = time.perf_counter()
    out = call()
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_SELF)
    return out, wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def child() -> list[dict[str, Any]]:
    from app.planner import ReplanRequest, parse_scenario, plan_mission, replan_mission

    sc = parse_scenario(scenario())
    parent, wall, cpu = _timed(lambda: plan_mission(sc, deadline=time.monotonic() + DEADLINE_S))
    rows = [
        {
            "case": "parent",
            "status": parent.status,
            "robots": parent.fleet_size,
            "completion_s": parent.completion_s,
            "completion_lb_epochs": parent.completion_lower_bound_epochs,
            "explored": parent.explored_cells,
            "wall_s": round(wall, 2),
            "cpu_s": round(cpu, 2),
            "message": parent.message,
        }
    ]
    for name, lose, more in (
        ("robot 1 lost, no reinforcements", 1, False),
        ("robot 1 lost, reinforcements", 1, True),
        ("every robot continues", None, False),
    ):
        request = ReplanRequest.model_validate(_report(parent, lose, more))
        plan, wall, cpu = _timed(
            lambda r=request: replan_mission(sc, parent, r, deadline=time.monotonic() + DEADLINE_S)
        )
        assert plan.replan is not None
        rows.append(
            {
                "case": name,
                "elapsed_s": request.elapsed_s,
                "status": plan.status,
                "robots": len(plan.robots),
                "continuing": len(plan.replan.continuing),
                "added": len(plan.replan.added),
                "completion_s": plan.completion_s,
                "completion_lb_epochs": plan.completion_lower_bound_epochs,
                "explored": plan.explored_cells,
                "explored_before": plan.replan.explored_before,
                "wall_s": round(wall, 2),
                "cpu_s": round(cpu, 2),
                "message": plan.message,
            }
        )
    rows.append(
        {"case": "peak", "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    )
    return rows


def main() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "bench.replan", "--child"], capture_output=True, text=True, check=True
    )
    rows = json.loads(out.stdout.strip().splitlines()[-1])
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    peak = rows[-1]["peak_rss_mb"]
    lines = [
        "# Replanning after losing a robot half-way (issue 10)",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}; commit {commit}; written "
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}. `PYTHONPATH=. python -m bench.replan`. Peak RSS {peak} MB.",
        "",
        "500 x 500 m at 10 m cells, 10% blocked, wheeled robots (12 available) at 1 m/s, ERR 0.7, "
        "TRT 3000 s, two launch points (opposite corners). The replans start half-way through the "
        "parent's horizon, every robot where the plan has it with the plan's battery, the explored "
        "cells as planned. Default limits, a 120 s deadline each; CPU = user + system.",
        "",
        "| case | at s | status | robots | continuing | added | completion s | compl. LB epochs "
        "| explored | explored before | CPU s | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows[:-1]:
        lines.append(
            f"| {r['case']} | {r.get('elapsed_s', 0):g} | {r['status']} | {r['robots']} | "
            f"{r.get('continuing', '-')} | {r.get('added', '-')} | {r['completion_s'] or '-'} | "
            f"{r['completion_lb_epochs'] or '-'} | {r['explored']} | {r.get('explored_before', '-')} | "
            f"{r['cpu_s']} | {r['wall_s']} |"
        )
    lines += ["", "Messages:", "", *(f"- {r['case']}: {r['message']}" for r in rows[:-1]), ""]
    (RESULTS / "replan.md").write_text("\n".join(lines))
    (RESULTS / "replan.json").write_text(json.dumps(rows, indent=1) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    if sys.argv[1:] == ["--child"]:
        sys.stdout.write(json.dumps(child()) + "\n")
    else:
        main()
