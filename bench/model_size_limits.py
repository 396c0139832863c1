"""What one model build costs, by its size, to size ``PlannerLimits.max_model_terms``.

    python -m bench.model_size_limits

Each case builds one model (the 'default' formulation's flow relaxation, or the per-robot RP
model) in a fresh interpreter, hands it to HiGHS (the translation every solve does first), and
records the model's size (integer variables, constraint terms counted before the build by
:mod:`app.planner.exact.model_size`, and terms Pyomo actually made), the seconds of the build and of the
translation, and the process's peak resident memory. No solve: the limit is about what a worker
can build. Writes bench/results/model_size_limits.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"

# (model, cols, rows, instants, robots): corridors over long horizons (the N^2 term of the
# exploration-count cut dominates) and an open grid over a short one (the linear families do).
CASES = [
    ("flow", 3, 1, 500, 5),
    ("flow", 3, 1, 1000, 5),
    ("flow", 3, 1, 1500, 5),
    ("flow", 3, 1, 2000, 5),
    ("flow", 10, 10, 100, 5),
    ("flow", 20, 20, 60, 5),
    ("robot", 3, 1, 1000, 1),
    ("robot", 10, 10, 40, 3),
]


def _scenario(cols: int, rows: int, instants: int, robots: int) -> dict[str, Any]:
    return {
        "name": f"{cols}x{rows}-N{instants}",
        "area": {"width_m": 10 * cols, "height_m": 10 * rows},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "exploration_rate": 1.0,
        "target_response_time_s": 10 * instants,
        "fleet": {"profile": "wheeled", "available": robots},
    }


def measure_one(kind: str, cols: int, rows: int, instants: int, robots: int) -> dict[str, Any]:
    """Build and translate one model in this process; its sizes, seconds and peak RSS."""
    import pyomo.environ as pyo

    from app.planner.compile.bounds import exploration_bound
    from app.planner.compile.instance import build_instance, paper_model_binaries
    from app.planner.exact.flow_model import build_flow_model, flow_model_size
    from app.planner.exact.model_size import flow_model_terms, robot_model_terms
    from app.planner.exact.robot_model import build_model
    from app.planner.exact.solver import _translate
    from app.planner.types.limits import PlannerLimits
    from app.planner.types.scenario import parse_scenario
    from app.planner.types.stopping import Stopper

    instance = build_instance(parse_scenario(_scenario(cols, rows, instants, robots)), limits=PlannerLimits())
    bound = exploration_bound(instance)
    if kind == "flow":
        counted, integers = flow_model_terms(instance), flow_model_size(instance)
    else:
        counted, integers = robot_model_terms(instance, robots), paper_model_binaries(instance, robots)
    started = time.perf_counter()
    if kind == "flow":
        model = build_flow_model(instance, robots, bound)
    else:
        model = build_model(instance, robots, bound)
    built = time.perf_counter()
    _translate(model, Stopper())
    translated = time.perf_counter()
    constraints = sum(1 for _ in model.component_data_objects(pyo.Constraint, active=True))
    return {
        "model": kind,
        "grid": f"{cols}x{rows}",
        "instants": instants,
        "robots": robots,
        "integer_variables": integers,
        "constraints": constraints,
        "terms_counted": counted,
        "build_s": round(built - started, 2),
        "translate_s": round(translated - built, 2),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
    }


def _run_case(case: tuple[str, int, int, int, int]) -> dict[str, Any]:
    code = (
        "import json, sys; from bench.model_size_limits import measure_one; "
        f"print(json.dumps(measure_one(*{case!r})))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def _report(rows: list[dict[str, Any]], commit: str) -> str:
    per_term = [(r["build_s"] + r["translate_s"]) / r["terms_counted"] * 1e6 for r in rows]
    lines = [
        "# Model size: what one build costs",
        "",
        f"`python -m bench.model_size_limits` on {commit}, "
        f"{datetime.now(UTC).isoformat(timespec='seconds')}, {os.cpu_count()} CPUs, "
        f"{platform.machine()}, Python {platform.python_version()}. One fresh process per row: "
        "build the model, hand it to HiGHS (no solve). Terms are counted before the build "
        "(app/planner/exact/model_size.py; a few per cent above what Pyomo keeps: fixed variables count).",
        "",
        "| model | grid | N | R | integer vars | constraints | terms | build s | to HiGHS s | "
        "us/term | peak RSS MB |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r, us in zip(rows, per_term, strict=True):
        lines.append(
            f"| {r['model']} | {r['grid']} | {r['instants']} | {r['robots']} | {r['integer_variables']:,} | "
            f"{r['constraints']:,} | {r['terms_counted']:,} | {r['build_s']} | {r['translate_s']} | "
            f"{us:.1f} | {r['peak_rss_mb']} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=RESULTS / "model_size_limits.md")
    args = parser.parse_args(argv)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    rows = []
    for case in CASES:
        row = _run_case(case)
        rows.append(row)
        sys.stderr.write(json.dumps(row) + "\n")
    args.out.write_text(_report(rows, commit or "unknown"))
    sys.stderr.write(f"written {args.out}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
