"""Run the suite in both formulations, side by side, on this machine; write bench/results/.

    python -m bench.run [--only NAME ...] [--paper-trial-s 30] [--paper-budget-s 90]

Each (case, formulation) runs in a fresh subprocess so its peak memory is its own.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bench.suite import Case, suite

RESULTS = Path(__file__).resolve().parent / "results"


def _run(case: Case, formulation: str, trial_s: float, budget_s: float) -> dict[str, Any]:
    payload = json.dumps(
        {
            "scenario": case.scenario,
            "formulation": formulation,
            "trial_limit_s": trial_s,
            "budget_s": budget_s,
        }
    )
    proc = subprocess.run(
        [sys.executable, "-m", "bench.run_one"],
        input=payload,
        capture_output=True,
        text=True,
        timeout=budget_s + 600,
    )
    if proc.returncode != 0:
        return {"formulation": formulation, "status": "error", "error": proc.stderr.strip()[-500:]}
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)


def _answer(r: dict[str, Any]) -> str:
    if r.get("status") in ("budget", "error"):
        return r["status"]
    if r.get("fleet_size") is None:
        frac = r.get("max_explorable_fraction")
        ub = r.get("max_explorable_fraction_upper_bound")
        return f"{r['status']} (max {_fmt(frac)} <= {_fmt(ub)})"
    budget = " (budget)" if r.get("time_limit_reached") else ""  # the deadline cut the search
    return f"R={r['fleet_size']}{budget}"


def write_table(rows: list[dict[str, Any]], path: Path) -> None:
    lines = [
        "# Benchmark: paper formulation vs default (one run, same machine)",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, run at {time.strftime('%Y-%m-%d %H:%M:%S')}",
        "",
        "| instance | cells | instants | answer (default) | R lower bound | completion | completion LB | "
        "proven? | default s | default MB | answer (paper) | paper completion | paper s | ratio | target |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        d, p = row["default"], row.get("paper")
        proven = d.get("optimal") if d.get("fleet_size") is not None else d.get("status") == "infeasible"
        ratio = "-"
        if p and p.get("status") not in (None, "error") and d.get("wall_time_s"):
            ratio = f"{p['wall_time_s'] / max(d['wall_time_s'], 1e-3):.0f}x"
            if p.get("status") not in ("optimal", "infeasible"):
                ratio = ">" + ratio  # the paper formulation stopped without a proof
        lines.append(
            "| "
            + " | ".join(
                [
                    row["name"],
                    _fmt(d.get("cells")),
                    _fmt(d.get("instants")),
                    _answer(d),
                    _fmt(d.get("fleet_size_lower_bound")),
                    _fmt(d.get("completion_epochs")),
                    _fmt(d.get("completion_lower_bound")),
                    _fmt(proven),
                    _fmt(d.get("wall_time_s")),
                    _fmt(d.get("peak_rss_mb")),
                    _answer(p) if p else "not run",
                    _fmt(p.get("completion_epochs")) if p else "-",
                    _fmt(p.get("wall_time_s")) if p else "-",
                    ratio,
                    row["target"] or "-",
                ]
            )
            + " |"
        )
    path.write_text("\n".join(lines) + "\n")


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for formulation, marker in (("default", "o"), ("paper", "s")):
        xs, ys = [], []
        for row in rows:
            r = row.get(formulation)
            d = row["default"]
            if r and r.get("wall_time_s") is not None and d.get("cells"):
                xs.append(d["cells"] * d["instants"])
                ys.append(max(r["wall_time_s"], 1e-3))
        ax.scatter(xs, ys, marker=marker, label=formulation)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("free cells x instants")
    ax.set_ylabel("wall time of the fleet search [s]")
    ax.set_title("sarplan: time against problem size (paper runs capped by their budget)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--only", nargs="*", help="run only these instances")
    parser.add_argument("--default-trial-s", type=float, default=30.0)
    parser.add_argument("--default-budget-s", type=float, default=280.0)
    parser.add_argument("--paper-trial-s", type=float, default=30.0)
    parser.add_argument("--paper-budget-s", type=float, default=90.0)
    parser.add_argument("--no-paper", action="store_true")
    args = parser.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    rows = []
    for case in suite():
        if args.only and case.name not in args.only:
            continue
        row: dict[str, Any] = {"name": case.name, "target": case.target}
        row["default"] = _run(case, "default", args.default_trial_s, args.default_budget_s)
        if case.run_paper and not args.no_paper:
            row["paper"] = _run(case, "paper", args.paper_trial_s, args.paper_budget_s)
        print(json.dumps(row), flush=True)
        rows.append(row)
    (RESULTS / "results.json").write_text(json.dumps(rows, indent=2))
    write_table(rows, RESULTS / "results.md")
    try:
        plot(rows, RESULTS / "time_vs_size.png")
    except ImportError:
        print("matplotlib not installed: no plot (pip install -e '.[bench]')", file=sys.stderr)
    print(f"wrote {RESULTS / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
