"""How fast a cancel stops each phase of the planner (issue 9, target 5).

    python -m bench.cancel_latency [--repeat 3]

For each case the planner runs in a thread of a fresh process; the main thread samples that
thread's stack every 20 ms and, once the planner is inside the phase asked for, sets the cancel
flag that ``should_stop`` reads. The latency is the time from the flag to ``PlanningCanceled``.
Phases, by the innermost planner frame: the greedy (``heuristics/greedy.py``), the state search
(``exact/state_search.py``), a model build (``exact/flow_model.py`` or ``exact/robot_model.py``),
the translation to HiGHS (``_translate`` in ``exact/solver.py``) and the solve (``_run_highs``).
In the service a worker's heartbeat polls the cancel every second (SARPLAN_HEARTBEAT_POLL), so a
user's cancel takes up to about one second more than measured here. This measures when the
planner returns, not when the CPU stops (a HiGHS run goes on in its thread until its next
callback): bench/stop_latency.py measures that, through the service's solver process.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"
SAMPLE_S = 0.02
WAIT_S = 120.0

PHASES = {
    "greedy": lambda f: "heuristics/greedy.py" in f,
    "state search": lambda f: "exact/state_search.py" in f,
    "model build": lambda f: "exact/flow_model.py" in f or "exact/robot_model.py" in f,
}


def _phase(frames: list[tuple[str, str]]) -> str | None:
    """The phase of a stack (outermost first): the solver's functions, else the innermost module."""
    names = {name for _, name in frames}
    if "_translate" in names:  # waiting for the translation thread
        return "translation"
    if "_run_highs" in names:
        return "solve"
    for filename, _ in reversed(frames):
        for phase, test in PHASES.items():
            if test(filename):
                return phase
    return None


def _stack(thread_id: int) -> list[tuple[str, str]]:
    frame = sys._current_frames().get(thread_id)
    out: list[tuple[str, str]] = []
    while frame is not None:
        out.append((frame.f_code.co_filename, frame.f_code.co_name))
        frame = frame.f_back
    return list(reversed(out))


def child(scenario: dict[str, Any], phase: str) -> dict[str, Any]:
    from app.planner import PlannerLimits, PlanningCanceled, parse_scenario, plan_mission

    flag = threading.Event()
    done: dict[str, Any] = {}

    def run() -> None:
        try:
            plan_mission(
                parse_scenario(scenario), limits=PlannerLimits(max_cells=20_000), should_stop=flag.is_set
            )
            done["outcome"] = "finished"
        except PlanningCanceled:
            done["outcome"] = "canceled"
        done["at"] = time.perf_counter()

    worker = threading.Thread(target=run, daemon=True)
    started = time.perf_counter()
    worker.start()
    assert worker.ident is not None
    flagged_at: float | None = None
    seen: set[str] = set()
    while worker.is_alive() and time.perf_counter() - started < WAIT_S:
        current = _phase(_stack(worker.ident))
        if current is not None:
            seen.add(current)
        if current == phase and flagged_at is None:
            flagged_at = time.perf_counter()
            flag.set()
        time.sleep(SAMPLE_S)
    worker.join(timeout=WAIT_S)
    result: dict[str, Any] = {
        "phase": phase,
        "phases_seen": sorted(seen),
        "outcome": done.get("outcome", "running"),
    }
    if flagged_at is not None and "at" in done:
        result["flagged_after_s"] = round(flagged_at - started, 3)
        result["latency_s"] = round(done["at"] - flagged_at, 3)
    return result


def _cases() -> list[tuple[str, str, dict[str, Any]]]:
    from bench.frontier_cases import family_t1, family_t2
    from bench.instances import SMALL_BATTERY, grid_scenario
    from bench.suite import suite

    suite_cases = {c.name: c.scenario for c in suite()}
    small = "t1-08-6x4-c8-err90-R6-n16-quadruped"
    maze = "t2-13-10pct-corner-c4-err90-R9-wheeled"
    t1 = {c.name: c.scenario for c in family_t1()}
    t2 = {c.name: c.scenario for c in family_t2()}
    # About the largest flow model the default limits build (58,044 integer variables).
    big_name = "16x16-10pct-small-battery-40"
    big = grid_scenario(
        big_name, 16, 16, 40, profile=SMALL_BATTERY, obstacle_fraction=0.1, seed=3, available=8
    )
    return [
        ("greedy", "100x100-10pct-wheeled", suite_cases["100x100-10pct-wheeled"]),
        ("state search", small, t1[small]),
        ("model build", maze, t2[maze]),
        ("translation", maze, t2[maze]),
        ("solve", maze, t2[maze]),
        ("model build", big_name, big),
        ("translation", big_name, big),
        ("solve", big_name, big),
    ]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--child", action="store_true")
    args = parser.parse_args()
    if args.child:
        payload = json.loads(sys.stdin.read())
        sys.stdout.write(json.dumps(child(payload["scenario"], payload["phase"])) + "\n")
        return
    rows = []
    for phase, name, scenario in _cases():
        for _ in range(args.repeat):
            proc = subprocess.run(
                [sys.executable, "-m", "bench.cancel_latency", "--child"],
                input=json.dumps({"scenario": scenario, "phase": phase}),
                capture_output=True,
                text=True,
                timeout=WAIT_S * 3,
            )
            line = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else "{}"
            row = {"case": name, **json.loads(line)}
            rows.append(row)
            sys.stderr.write(json.dumps(row) + "\n")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "cancel_latency.json").write_text(json.dumps(rows, indent=2) + "\n")
    lines = [
        "# Cancel latency per planner phase (issue 9, target 5)",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, run at "
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}. `python -m bench.cancel_latency --repeat {args.repeat}`.",
        "Latency: from the cancel flag (set once the planner thread was sampled inside the phase) to "
        "PlanningCanceled. In the service add up to the heartbeat's 1 s cancel poll.",
        "",
        "| phase | case | flagged after s | latency s | outcome |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.get('phase')} | {r['case']} | {r.get('flagged_after_s', '-')} | "
            f"{r.get('latency_s', 'phase not reached')} | {r.get('outcome')} |"
        )
    worst = {}
    for r in rows:
        if "latency_s" in r:
            worst[r["phase"]] = max(worst.get(r["phase"], 0.0), r["latency_s"])
    lines += ["", "Worst latency per phase: " + ", ".join(f"{p} {s:.3f} s" for p, s in worst.items()), ""]
    (RESULTS / "cancel_latency.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
