"""Time one scenario's plan with one formulation, with the HiGHS translation and runs timed apart.

    PYTHONPATH=<checkout> python -m bench.column_order paper-500x500-quadruped --formulation paper

Run from the checkout whose solver is measured (PYTHONPATH decides which ``app`` is imported).
Prints one JSON line: the answer, the wall time of ``plan_mission``, and per HiGHS solve the
translation time, the run time, the node count and the columns and rows handed to HiGHS. Used for
bench/results/column_order.md (the column order of our own translation).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

import pyomo.environ as pyo

import app.planner.exact.solver as solver
from app.planner import parse_scenario, plan_mission

SCENARIOS = Path("/work/shared/scenarios")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
LARGEST_FLOW = "16x16-10pct-small-battery-40"
"""bench/cancel_latency.py's largest flow model (58,044 integer variables): the translation's cost."""


def _translate_only(repeat: int) -> None:
    """Time the first solve's translation ``repeat`` times, print it and exit (no HiGHS run)."""
    from app.planner.types.stopping import Stopper

    def run(model: Any, *args: Any, **kwargs: Any) -> Any:
        times, cpu = [], []
        for _ in range(repeat):
            started, started_cpu = time.perf_counter(), time.process_time()
            highs, _pairs = solver._translate(model, Stopper())
            times.append(round(time.perf_counter() - started, 3))
            cpu.append(round(time.process_time() - started_cpu, 3))
        lp = highs.getLp()
        out = {
            "checkout": str(Path(solver.__file__).resolve().parents[3]),
            "translate_s": times,
            "translate_cpu_s": cpu,
            "columns": int(lp.num_col_),
            "rows": int(lp.num_row_),
            "nonzeros": len(lp.a_matrix_.index_),
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        }
        sys.stdout.write(json.dumps(out) + "\n")
        raise SystemExit(0)

    solver._run = run


def _scenario(name: str) -> dict[str, Any]:
    if name == LARGEST_FLOW:
        from bench.instances import SMALL_BATTERY, grid_scenario

        return grid_scenario(
            name, 16, 16, 40, profile=SMALL_BATTERY, obstacle_fraction=0.1, seed=3, available=8
        )
    for folder in (SCENARIOS, EXAMPLES):
        path = folder / f"{name}.json"
        if path.exists():
            data: dict[str, Any] = json.loads(path.read_text())
            return data
    raise SystemExit(f"no scenario {name}")


def _pyomo_translate(model: Any, stop: Any) -> tuple[Any, list[tuple[Any, int]]]:
    """The translation before our own (solver.py before 846ac8c): Pyomo's persistent HiGHS
    interface builds the instance; its variable map gives the columns."""
    from pyomo.contrib.solver.solvers.highs import Highs

    interface = Highs()
    interface.set_instance(model)
    columns: dict[int, int] = interface._pyomo_var_to_solver_var_map
    pairs = [
        (var, columns[id(var)])
        for var in model.component_data_objects(pyo.Var, active=True)
        if id(var) in columns
    ]
    return interface._solver_model, pairs


def _same_order(ours: list[tuple[Any, int]], pyomo: list[tuple[Any, int]]) -> bool:
    """Whether the variables both translations give columns have the same columns."""
    theirs = {id(var): col for var, col in pyomo}
    return all(theirs[id(var)] == col for var, col in ours if id(var) in theirs)


def _instrument(solves: list[dict[str, Any]], translation: str, compare: bool) -> None:
    """Wrap the solver's translation and run to time them apart (the module's own functions)."""
    translate = _pyomo_translate if translation == "pyomo" else solver._translate
    run = solver._run

    def timed_translate(model: Any, stop: Any) -> Any:
        started = time.perf_counter()
        highs, pairs = translate(model, stop)
        lp = highs.getLp()
        solve: dict[str, Any] = {
            "translate_s": round(time.perf_counter() - started, 3),
            "columns": int(lp.num_col_),
            "rows": int(lp.num_row_),
        }
        if compare:
            solve["same_order_as_pyomo"] = _same_order(pairs, _pyomo_translate(model, stop)[1])
        solves.append(solve)
        return highs, pairs

    def timed_run(*args: Any, **kwargs: Any) -> Any:
        started = time.perf_counter()
        result = run(*args, **kwargs)
        highs = result[0]
        info = highs.getInfo()
        solves[-1].update(
            total_s=round(time.perf_counter() - started, 3),
            nodes=int(info.mip_node_count),
            lp_iterations=int(info.simplex_iteration_count),
            status=highs.modelStatusToString(highs.getModelStatus()),
        )
        solves[-1]["highs_s"] = round(solves[-1]["total_s"] - solves[-1]["translate_s"], 3)
        return result

    solver._translate = timed_translate
    solver._run = timed_run


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("scenario")
    parser.add_argument("--formulation", default="paper")
    parser.add_argument("--time-limit-s", type=float, default=3600.0)
    parser.add_argument(
        "--translate", choices=["own", "pyomo"], default="own", help="pyomo: the persistent interface"
    )
    parser.add_argument("--compare-order", action="store_true", help="check the order against pyomo's")
    parser.add_argument("--translate-only", type=int, default=0, help="time the first translation N times")
    args = parser.parse_args()
    data = _scenario(args.scenario)
    data["solver"] = {"formulation": args.formulation, "time_limit_s": args.time_limit_s}
    solves: list[dict[str, Any]] = []
    if args.translate_only:
        _translate_only(args.translate_only)
    else:
        _instrument(solves, args.translate, args.compare_order)
    load = os.getloadavg()
    started = time.perf_counter()
    plan = plan_mission(parse_scenario(data))
    wall = time.perf_counter() - started
    out = {
        "checkout": str(Path(solver.__file__).resolve().parents[3]),
        "scenario": args.scenario,
        "formulation": args.formulation,
        "translate": args.translate,
        "fleet_size": plan.fleet_size,
        "status": plan.status,
        "proven_minimal": plan.fleet_size_proven_minimal,
        "completion_epochs": plan.completion_epochs,
        "trials": [(t.fleet_size, t.outcome) for t in plan.trials],
        "wall_s": round(wall, 2),
        "translate_s": round(sum(s["translate_s"] for s in solves), 2),
        "highs_s": round(sum(s.get("highs_s", 0.0) for s in solves), 2),
        "solves": solves,
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "load_before": [round(x, 2) for x in load],
        "load_after": [round(x, 2) for x in os.getloadavg()],
    }
    sys.stdout.write(json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
