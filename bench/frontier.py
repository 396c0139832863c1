"""The frontier benchmark of issue 9: run the families of bench/frontier_cases.py, check each
instance against its family's target, write bench/results/frontier.md and frontier.json.

    python -m bench.frontier [--family T1 ...] [--limit N] [--budget-s S] [--fresh]
    python -m bench.frontier --report-only     # rewrite frontier.md from frontier.json

Each instance runs in a fresh subprocess (``python -m bench.frontier --child``: the job as JSON on
stdin, one JSON line out) with a hard timeout of its budget plus a margin, so one slow case cannot
hang the run. The child plans with ``PlannerLimits()`` defaults and
``plan_mission(..., deadline=time.monotonic() + budget_s)`` (budget 30 s for T1 and T2, 60 s for
T3, T4 and TT, unless ``--budget-s``), and measures:

- ``cpu_s``: user + system CPU of the whole child process (every thread, HiGHS's included:
  ``getrusage(RUSAGE_SELF)``) from just before ``parse_scenario`` to the plan; interpreter start
  and imports are not in it (``cpu_process_s`` is the child's CPU from its start);
- ``wall_s``: wall time of ``parse_scenario`` + ``plan_mission``;
- ``peak_rss_mb``: the child's peak resident memory (imports included, about 90 MB);
- ``trials_done_cpu_s``: CPU at the search's last progress report (after its last trial): what
  comes after it (for an infeasible mission, the best coverage and the explanation) is the rest.

The child also replays every plan independently of the planner (moves, explored cells, K,
completion and eq. 8 energy from the paths; see ``check_plan``), so a wrong-looking answer shows as
``check`` problems. Rows are merged into an existing frontier.json by name (``--fresh`` starts
over); each row carries the planner code it ran against (commit and a hash of app/planner).
Targets are checked here, never by tests: this is a benchmark.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from decimal import Decimal
from pathlib import Path
from typing import Any

from bench.frontier_cases import FAMILIES, Case, cases, free_cells, neighbours, reachable_cells, start_cells

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"
IMPORT_RETRIES = 3
"""A child that cannot import the planner (others are reorganising it) is retried after a minute."""


# --- the child: one instance, in this process -------------------------------------------------


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _motion_w(points: list[tuple[float, float]], speed: float) -> float:
    """Piecewise linear through (0, 0) and the measured points, extrapolated along the last segment."""
    pts = [(0.0, 0.0), *sorted((float(s), float(p)) for s, p in points)]
    for (s0, p0), (s1, p1) in itertools.pairwise(pts):
        if speed <= s1:
            return p0 + (p1 - p0) * (speed - s0) / (s1 - s0)
    (s0, p0), (s1, p1) = pts[-2], pts[-1]
    return p1 + (p1 - p0) * (speed - s1) / (s1 - s0)


def check_plan(doc: dict[str, Any], plan: dict[str, Any]) -> list[str]:
    """Problems found by replaying the plan from its paths, independently of the planner's code:
    free cells, N, K from the document; every path starts at a start (or launch point) cell and
    moves to a free neighbour (or stays); explored cells by t_N >= K; completion = instants with fewer than K
    explored; battery by eq. 8 (constant P_TX: no base station here) >= 0 at every instant and equal
    to the plan's; and the plan's numbers against its own bounds."""
    problems: list[str] = []
    free = free_cells(doc)
    starts = start_cells(doc)
    connectivity = doc.get("connectivity", 8)
    epoch = Decimal(str(doc["epoch_s"])) if "epoch_s" in doc else None
    if epoch is None:
        epoch = Decimal(str(doc["cell_size_m"])) / Decimal(str(doc["speed_mps"]))
    n = math.floor(Decimal(str(doc["target_response_time_s"])) / epoch)
    k = math.ceil(Decimal(str(doc["exploration_rate"])) * len(free))
    grid = plan["grid"]
    for key, mine in (("free_cells", len(free)), ("instants", n), ("required_cells", k)):
        if grid[key] != mine:
            problems.append(f"grid.{key} {grid[key]} != {mine}")
    reach = reachable_cells(doc)
    if plan["feasible"] and reach < k:
        problems.append(f"feasible, but only {reach} cells are reachable and K = {k}")
    if plan["fleet_size"] is not None:
        if plan["fleet_size"] < plan["fleet_size_lower_bound"]:
            problems.append("fleet_size below its lower bound")
        lb = plan["completion_lower_bound_epochs"]
        if lb is not None and plan["completion_epochs"] < lb:
            problems.append("completion below its lower bound")
        if plan["fleet_size_proven_minimal"] and plan["fleet_size"] != plan["fleet_size_lower_bound"]:
            problems.append("proven minimal, but fleet_size != fleet_size_lower_bound")
    robots = plan["robots"]
    if not plan["feasible"]:
        return problems
    if len(robots) != plan["fleet_size"]:
        problems.append(f"{len(robots)} robot paths for a fleet of {plan['fleet_size']}")
    paths: list[list[tuple[int, int]]] = []
    for robot in robots:
        path = [(p["col"], p["row"]) for p in robot["path"]]
        if [p["instant"] for p in robot["path"]] != list(range(1, n + 1)):
            problems.append(f"robot {robot['robot_id']}: path instants are not 1..{n}")
            return problems
        if path[0] not in starts:
            problems.append(f"robot {robot['robot_id']} starts at {path[0]}, not at a start {sorted(starts)}")
        for t, (a, b) in enumerate(itertools.pairwise(path), start=1):
            if b not in free or (a != b and b not in neighbours(a, connectivity)):
                problems.append(f"robot {robot['robot_id']}: illegal move {a} -> {b} at t{t}")
                break
        paths.append(path)
    profile = plan["profile"]
    e = float(epoch)
    fixed = (profile["rx_w"] + profile["idle_w"]) * e
    motion = _motion_w(profile["motion_w_at_mps"], float(doc["speed_mps"])) * e
    sensing = (profile["sensing_w"] + profile["tx_w"]) * e
    battery = [float(profile["battery_j"])] * len(paths)
    # The energy horizon (README "Energy horizon"): the fixed draw is paid on every transition
    # ("trt"), before the completion instant tau ("completion"), or before each robot's last
    # move ("last_move"); with the last two nobody moves after tau.
    horizon = doc.get("energy_horizon", "trt")
    counts: list[int] = []
    seen: set[tuple[int, int]] = set()
    for t in range(n):
        seen.update(path[t] for path in paths)
        counts.append(len(seen))
    tau = next((t for t, c in enumerate(counts) if c >= k), n - 1)
    charged = [n - 1] * len(paths)
    if horizon != "trt":
        for i, path in enumerate(paths):
            if any(path[t] != path[tau] for t in range(tau, n)):
                problems.append(f"robot {i + 1} moves after completion under {horizon!r}")
            moves = [t for t in range(tau) if path[t + 1] != path[t]]
            charged[i] = tau if horizon == "completion" else (moves[-1] + 1 if moves else 0)
    explored = {path[0] for path in paths}
    for t in range(n - 1):
        for i, path in enumerate(paths):
            a, b = path[t], path[t + 1]
            cost = fixed if t < charged[i] else 0.0
            if a != b:
                cost += motion * (math.sqrt(2) if a[0] != b[0] and a[1] != b[1] else 1.0)
            if b not in explored:
                cost += sensing
            battery[i] -= cost
            if battery[i] < -1e-6:
                problems.append(f"robot {i + 1}: battery {battery[i]:.1f} J < 0 at t{t + 2}")
                battery[i] = math.inf  # report once
            reported = robots[i]["battery_j"][t + 1]
            if math.isfinite(battery[i]) and abs(reported - battery[i]) > 1e-3 * max(1.0, abs(battery[i])):
                problems.append(f"robot {i + 1}: battery {reported} reported, {battery[i]:.3f} replayed")
                battery[i] = math.inf
        explored.update(path[t + 1] for path in paths)
    if counts[-1] < k:
        problems.append(f"{counts[-1]} cells explored by t_N, K = {k}")
    completion = sum(1 for c in counts if c < k)
    if plan["completion_epochs"] != completion:
        problems.append(f"completion {plan['completion_epochs']} reported, {completion} replayed")
    if plan["explored_cells"] != counts[-1]:
        problems.append(f"explored_cells {plan['explored_cells']} reported, {counts[-1]} replayed")
    return problems


def _trials(trials: list[Any]) -> list[dict[str, Any]]:
    return [
        {"fleet_size": t.fleet_size, "outcome": t.outcome, "reason": t.reason[:300]}
        for t in trials
        if t.outcome != "infeasible_by_bound"
    ]


def child(job: dict[str, Any]) -> dict[str, Any]:
    from app.planner import PlannerLimits, PlanningTimeLimit, SearchProgress, parse_scenario, plan_mission

    doc = dict(job["scenario"])
    budget_s = float(job["budget_s"])
    doc["solver"] = {**doc.get("solver", {}), "time_limit_s": budget_s}
    limits = PlannerLimits()
    out: dict[str, Any] = {}
    last_report: list[float] = []

    first_plan: list[float] = []

    def on_progress(progress: SearchProgress) -> None:
        last_report[:] = [_cpu_s() - cpu0, time.perf_counter() - wall0]
        if progress.best is not None and not first_plan:
            # When a dashboard polling the mission first sees a plan (its best so far).
            first_plan[:] = [time.perf_counter() - wall0, progress.best.fleet_size]

    cpu0, wall0 = _cpu_s(), time.perf_counter()
    try:
        parsed = parse_scenario(doc, limits)
        deadline = time.monotonic() + budget_s
        plan = plan_mission(parsed, limits=limits, deadline=deadline, on_progress=on_progress)
    except PlanningTimeLimit as exc:
        out.update(status="budget", trials_all=exc.trials)
    else:
        out.update(plan=plan)
    cpu_s, wall_s = _cpu_s() - cpu0, time.perf_counter() - wall0
    result: dict[str, Any] = {}
    if "plan" in out:
        plan = out["plan"]
        data = plan.model_dump(mode="json")
        result.update(
            status=plan.status,
            free_cells=plan.grid.free_cells,
            required_cells=plan.grid.required_cells,
            instants=plan.grid.instants,
            fleet_size=plan.fleet_size,
            fleet_size_lower_bound=plan.fleet_size_lower_bound,
            proven_minimal=plan.fleet_size_proven_minimal,
            optimal=plan.optimal,
            completion_epochs=plan.completion_epochs,
            completion_lower_bound_epochs=plan.completion_lower_bound_epochs,
            explored_fraction=plan.explored_fraction,
            max_explorable_fraction=plan.max_explorable_fraction,
            max_explorable_fraction_upper_bound=plan.max_explorable_fraction_upper_bound,
            time_limit_reached=plan.time_limit_reached,
            trials=_trials(plan.trials),
            bound_trials=sum(1 for t in plan.trials if t.outcome == "infeasible_by_bound"),
            check=check_plan(job["scenario"], data),
        )
    else:
        trials = out["trials_all"]
        result.update(
            status="budget",
            trials=_trials(trials),
            bound_trials=sum(1 for t in trials if t.outcome == "infeasible_by_bound"),
            check=[],
        )
    if first_plan:
        result.update(first_plan_wall_s=round(first_plan[0], 3), first_plan_fleet_size=int(first_plan[1]))
    if last_report:  # the fleet search's last progress report: after its last trial
        result.update(trials_done_cpu_s=round(last_report[0], 3), trials_done_wall_s=round(last_report[1], 3))
    result.update(
        cpu_s=round(cpu_s, 3),
        wall_s=round(wall_s, 3),
        cpu_process_s=round(_cpu_s(), 3),
        peak_rss_mb=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    )
    return result


# --- the parent: one subprocess per instance --------------------------------------------------


def _planner_fingerprint() -> dict[str, Any]:
    h = hashlib.sha256()
    for path in sorted((ROOT / "app" / "planner").rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            h.update(str(path.relative_to(ROOT)).encode())
            h.update(path.read_bytes())
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "app/planner"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = "unknown", ""
    return {"commit": commit, "planner_dirty": bool(dirty), "planner_sha256": h.hexdigest()[:12]}


def _import_broken(stderr: str) -> bool:
    return any(s in stderr for s in ("ImportError", "ModuleNotFoundError", "SyntaxError", "IndentationError"))


def run_case(case: Case, budget_s: float, margin_s: float) -> dict[str, Any]:
    payload = json.dumps({"scenario": case.scenario, "budget_s": budget_s})
    for attempt in range(1, IMPORT_RETRIES + 2):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "bench.frontier", "--child"],
                input=payload,
                capture_output=True,
                text=True,
                timeout=budget_s + margin_s,
                cwd=ROOT,
            )
        except subprocess.TimeoutExpired:
            return {
                "status": "timeout",
                "error": f"killed after {budget_s + margin_s:.0f} s (budget {budget_s:.0f} s + margin)",
                "wall_s": round(time.perf_counter() - started, 3),
                "check": [],
            }
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        child_cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if proc.returncode == 0:
            result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
            result["cpu_child_rusage_s"] = round(child_cpu, 3)
            result["attempts"] = attempt
            return result
        if not _import_broken(proc.stderr) or attempt > IMPORT_RETRIES:
            break
        print(f"{case.name}: the planner does not import (being edited?); retry in 60 s", flush=True)
        time.sleep(60)
    return {"status": "error", "error": proc.stderr.strip()[-800:], "check": [], "attempts": attempt}


def met_target(family: str, r: dict[str, Any]) -> bool:
    status = r.get("status")
    if status not in ("optimal", "feasible", "infeasible", "unknown"):
        return False
    if r.get("check"):
        return False  # a plan that does not replay meets nothing
    proven = status in ("optimal", "infeasible")
    if family == "T1":
        return proven and r["cpu_s"] <= 2.0
    if family == "T2":
        return proven and r["cpu_s"] <= 10.0
    fleet, lb = r.get("fleet_size"), r.get("fleet_size_lower_bound")
    completion, clb = r.get("completion_epochs"), r.get("completion_lower_bound_epochs")
    if family == "T3":
        if status == "infeasible":
            fleet_ok = completion_ok = True
        else:
            fleet_ok = bool(r.get("proven_minimal"))
            completion_ok = status == "optimal" or (
                completion is not None and clb is not None and completion <= 1.01 * clb
            )
        return fleet_ok and completion_ok and r["wall_s"] < 60.0 and r["peak_rss_mb"] < 4096.0
    if family == "T4":
        if status == "infeasible":
            fleet_ok = completion_ok = True
        else:
            within_one = fleet is not None and lb is not None and fleet <= lb + 1
            fleet_ok = bool(r.get("proven_minimal")) or within_one
            completion_ok = completion is not None and clb is not None and completion <= 1.05 * clb
        return fleet_ok and completion_ok and r["wall_s"] < 60.0
    if family == "K1":
        planned = status in ("optimal", "feasible") and fleet is not None and lb is not None
        completion_ok = completion is not None and clb is not None and completion <= 1.05 * clb
        fleet_ok = planned and fleet <= lb + 1
        return fleet_ok and completion_ok and r["wall_s"] < 300.0 and r["peak_rss_mb"] < 4096.0
    if family == "EH":
        # A plan under the energy horizon, within the budget, its fleet within 1 of its bound.
        planned = status in ("optimal", "feasible") and fleet is not None and lb is not None
        return planned and fleet <= lb + 1 and r["wall_s"] < 60.0
    if family == "TT":
        # A plan within the budget: the search may then spend the rest of it (to its deadline)
        # on an earlier completion, so what counts is when a plan of at most `available` robots
        # was first reported (what a dashboard polling the mission sees), or the end.
        planned = status in ("optimal", "feasible") and r.get("fleet_size") is not None
        first = r.get("first_plan_wall_s")
        in_time = r["wall_s"] < 60.0 or (first is not None and first < 60.0)
        return planned and r["fleet_size"] <= r["available"] and in_time
    raise ValueError(family)


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _gap(r: dict[str, Any]) -> float | None:
    c, lb = r.get("completion_epochs"), r.get("completion_lower_bound_epochs")
    if c is None or lb is None:
        return None
    return (c - lb) / lb if lb else (0.0 if c == 0 else math.inf)


def _trials_text(r: dict[str, Any]) -> str:
    parts = []
    if r.get("bound_trials"):
        parts.append(f"{r['bound_trials']}x bound")
    short = {"infeasible": "inf", "optimal": "opt", "feasible": "feas", "unknown": "unk"}
    for t in r.get("trials", []):
        parts.append(f"R{t['fleet_size']} {short.get(t['outcome'], t['outcome'])}")
    return ", ".join(parts) or "-"


def _answer(r: dict[str, Any]) -> str:
    status = str(r.get("status", "-"))
    if r.get("time_limit_reached"):
        status += " (deadline)"
    return status


def summaries(rows: list[dict[str, Any]]) -> list[str]:
    lines = []
    for code, fam in FAMILIES.items():
        mine = [r for r in rows if r["family"] == code]
        if not mine:
            continue
        met = sum(1 for r in mine if r["met_target"])
        cpu = max((r.get("cpu_s") or 0.0) for r in mine)
        wall = max((r.get("wall_s") or 0.0) for r in mine)
        gaps = [g for r in mine if (g := _gap(r)) is not None]
        worst_gap = f", worst completion gap {max(gaps) * 100:.1f}%" if gaps else ""
        lines.append(
            f"- **{code} {fam.label}**: {met}/{len(mine)} met the target ({fam.target}); "
            f"max CPU {cpu:.2f} s, max wall {wall:.2f} s{worst_gap}."
        )
    return lines


def notes(rows: list[dict[str, Any]]) -> list[str]:
    """Things worth a look, found from the rows (not targets)."""
    out = []
    for r in rows:
        wall, budget, cpu = r.get("wall_s") or 0.0, r["budget_s"], r.get("cpu_s") or 0.0
        done = r.get("trials_done_cpu_s")
        if wall > budget + 2.0:
            out.append(f"`{r['name']}`: returned {wall - budget:.1f} s after its deadline ({budget:.0f} s).")
        if done is not None and cpu > 1.0 and cpu - done > 0.5 * cpu:
            out.append(
                f"`{r['name']}`: {r.get('status')} decided after {done:.2f} s CPU; the rest of its "
                f"{cpu:.2f} s came after the last trial (best coverage, then the explanation: "
                "shortest TRT, binding resource)."
            )
        planned = r.get("status") in ("optimal", "feasible", "infeasible", "unknown")
        if planned and not r.get("time_limit_reached") and wall >= budget - 0.5:
            out.append(f"`{r['name']}`: ran to its deadline, but the plan says time_limit_reached false.")
        if r.get("planner_changed_during_run"):
            out.append(
                f"`{r['name']}`: app/planner changed on disk while it ran "
                "(others' edits; the child imports at its start)."
            )
        if r.get("check"):
            out.append(f"`{r['name']}`: the replay disagrees: {'; '.join(r['check'])}")
    return [f"- {line}" for line in out] or ["- none"]


def write_markdown(rows: list[dict[str, Any]], meta: dict[str, Any], path: Path) -> None:
    lines = [
        "# Frontier benchmark (issue 9)",
        "",
        f"Machine: {meta['machine']}. Written {meta['written_at']}; planner code per row "
        "(commit, whether app/planner had uncommitted edits, hash of app/planner): "
        + ", ".join(sorted({r.get("code", "-") for r in rows}))
        + ".",
        "",
        "`python -m bench.frontier` (cases in `bench/frontier_cases.py`). Each instance in a fresh "
        "process, `PlannerLimits()` defaults, a deadline of the budget (T1/T2 30 s, T3/T4 60 s). "
        "CPU = user + system of the child process (all threads) over parse + plan, imports excluded; "
        "wall = parse + plan; 'trials done' = CPU when the fleet search reported its last trial "
        "(for an infeasible mission the best coverage and the explanation follow, 5 s each at most); "
        "'first plan' = wall time when the search first reported a plan (its best so far, what a "
        "dashboard polling the mission sees; the search may go on improving it to its deadline); "
        "RSS = the child's peak. "
        "`check` = problems found by replaying the plan "
        "independently (moves, K, completion, eq. 8 battery); `ok` when none.",
        "",
        "## Summary",
        "",
        *summaries(rows),
        "",
        "## Notes (found from the rows)",
        "",
        *notes(rows),
        "",
        "## Instances",
        "",
        "| family | instance | free (reachable) | K | instants | TFS | status | R | R LB | minimal? | "
        "completion | compl. LB | gap % | CPU s | trials done CPU s | wall s | first plan s | RSS MB | "
        "check | met | trials |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        gap = _gap(r)
        check = "ok" if not r.get("check") else "; ".join(r["check"])[:200]
        if r.get("error"):
            check = r["error"].splitlines()[-1][:200] if r["error"] else r["status"]
        lines.append(
            "| "
            + " | ".join(
                [
                    r["family"],
                    r["name"],
                    f"{_fmt(r.get('free_cells'))} ({r['reachable_cells']})",
                    _fmt(r.get("required_cells")),
                    _fmt(r.get("instants")),
                    str(r["available"]),
                    _answer(r),
                    _fmt(r.get("fleet_size")),
                    _fmt(r.get("fleet_size_lower_bound")),
                    _fmt(r.get("proven_minimal")),
                    _fmt(r.get("completion_epochs")),
                    _fmt(r.get("completion_lower_bound_epochs")),
                    "-" if gap is None else f"{gap * 100:.1f}",
                    _fmt(r.get("cpu_s")),
                    _fmt(r.get("trials_done_cpu_s")),
                    _fmt(r.get("wall_s")),
                    _fmt(r.get("first_plan_wall_s")),
                    _fmt(r.get("peak_rss_mb"), 0),
                    check,
                    "**yes**" if r["met_target"] else "no",
                    _trials_text(r),
                ]
            )
            + " |"
        )
    path.write_text("\n".join(lines) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", nargs="*", choices=sorted(FAMILIES), help="run only these families")
    parser.add_argument("--limit", type=int, help="run only the first N instances of each family")
    parser.add_argument("--only", nargs="*", help="run only these instance names")
    parser.add_argument("--budget-s", type=float, help="deadline of each search (default: per family)")
    parser.add_argument("--margin-s", type=float, default=60.0, help="hard timeout = budget + this")
    parser.add_argument("--fresh", action="store_true", help="do not merge into the existing results")
    parser.add_argument("--report-only", action="store_true", help="rewrite frontier.md from frontier.json")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        sys.stdout.write(json.dumps(child(json.loads(sys.stdin.read()))) + "\n")
        return 0
    if args.report_only:
        saved = json.loads((RESULTS / "frontier.json").read_text())
        write_markdown(saved["rows"], saved["meta"], RESULTS / "frontier.md")
        return 0

    selected = [c for c in cases() if not args.family or c.family in args.family]
    if args.only:
        selected = [c for c in selected if c.name in args.only]
    if args.limit is not None:
        per: dict[str, int] = {}
        kept = []
        for c in selected:
            per[c.family] = per.get(c.family, 0) + 1
            if per[c.family] <= args.limit:
                kept.append(c)
        selected = kept

    RESULTS.mkdir(parents=True, exist_ok=True)
    json_path, md_path = RESULTS / "frontier.json", RESULTS / "frontier.md"
    old: dict[str, dict[str, Any]] = {}
    if json_path.exists() and not args.fresh:
        old = {r["name"]: r for r in json.loads(json_path.read_text()).get("rows", [])}
    order = {c.name: i for i, c in enumerate(cases())}
    meta = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"}

    for case in selected:
        fp = _planner_fingerprint()
        budget = args.budget_s if args.budget_s is not None else FAMILIES[case.family].budget_s
        result = run_case(case, budget, args.margin_s)
        fp_after = _planner_fingerprint()
        row: dict[str, Any] = {
            "family": case.family,
            "name": case.name,
            "note": case.note,
            "available": case.scenario["fleet"]["available"],
            "reachable_cells": reachable_cells(case.scenario),
            "budget_s": budget,
            **result,
            "code": f"{fp['commit']}{'+dirty' if fp['planner_dirty'] else ''} {fp['planner_sha256']}",
            "planner_changed_during_run": fp != fp_after,
            "run_at": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
        row.setdefault("free_cells", len(free_cells(case.scenario)))
        row["met_target"] = met_target(case.family, row)
        old[case.name] = row
        rows = sorted((r for r in old.values() if r["name"] in order), key=lambda r: order[r["name"]])
        meta["written_at"] = time.strftime("%Y-%m-%d %H:%M:%S")
        json_path.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
        write_markdown(rows, meta, md_path)
        print(
            f"{case.family} {case.name}: {row.get('status')} R={row.get('fleet_size')}"
            f"/{row.get('fleet_size_lower_bound')} c={row.get('completion_epochs')}"
            f"/{row.get('completion_lower_bound_epochs')} cpu={row.get('cpu_s')} wall={row.get('wall_s')}"
            f" met={row['met_target']} check={row.get('check')}",
            flush=True,
        )
    print(f"wrote {md_path} and {json_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
