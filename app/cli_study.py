"""``sarplan study STUDY.json``: every point of a study planned in this process (or a pool of
them), the table printed, the study document and the figures written."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from pydantic import JsonValue

from app.planner import (
    FieldIssue,
    InvalidScenarioError,
    Plan,
    PointOutcome,
    SarplanError,
    Study,
    StudyTable,
    check_points,
    parse_scenario,
    parse_study,
    plan_mission,
    plan_with_curves,
    study_table,
    validate_scenario,
)

PointResult = Plan | SarplanError


def add_parser(sub: Any, positive_int: Callable[[str], int], positive_float: Callable[[str], float]) -> None:
    p = sub.add_parser("study", help="plan every point of a study and write its table and figures")
    p.add_argument("study", help="study JSON file: name, scenario, vary, curves (README 'Studies')")
    p.add_argument("--out", help="write the study document (the table, as GET /studies/{id} shows it) here")
    p.add_argument("--plot", metavar="DIR", help="write the study's figures (SVG and PNG) into DIR")
    p.add_argument(
        "--jobs",
        type=positive_int,
        default=os.cpu_count() or 1,
        help="points planned at once, each in a process of its own (default: the CPU count)",
    )
    p.add_argument(
        "--time-budget-s",
        type=positive_float,
        default=None,
        help="wall-clock budget of each point's search (default: none; work limits bound it)",
    )
    p.set_defaults(func=run)


def _print_issues(source: str, issues: list[FieldIssue]) -> None:
    print(f"sarplan: invalid study {source}:", file=sys.stderr)
    for issue in issues:
        print(f"  {issue.pointer or '/'}: {issue.message}", file=sys.stderr)


def _validated(data: Any) -> Study:
    """The study, every point validated as a mission is (the built-in profiles), stopping after
    the first few failing points."""
    study = parse_study(data)
    check_points(study, lambda point: validate_scenario(study.scenario(point)))
    return study


def plan_point(
    document: dict[str, Any], curve_fleet_sizes: list[int] | None, budget_s: float | None
) -> PointResult:
    """One point's plan (with its curves when asked), or the error that ended its search."""
    deadline = None if budget_s is None else time.monotonic() + budget_s
    try:
        scenario = parse_scenario(document)
        if curve_fleet_sizes:
            return plan_with_curves(scenario, curve_fleet_sizes, deadline=deadline)
        return plan_mission(scenario, deadline=deadline)
    except SarplanError as exc:
        return exc


def _results(study: Study, jobs: int, budget_s: float | None) -> Iterator[tuple[int, PointResult]]:
    """(index, result) of every point as it finishes."""
    sizes = study.curve_fleet_sizes
    if jobs == 1 or len(study.points) == 1:
        for point in study.points:
            yield point.index, plan_point(study.document(point), sizes, budget_s)
        return
    # spawn: each planning process starts clean (HiGHS keeps a thread pool per process).
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(study.points)), mp_context=context) as pool:
        futures: dict[Future[PointResult], int] = {
            pool.submit(plan_point, study.document(point), sizes, budget_s): point.index
            for point in study.points
        }
        for future in as_completed(futures):
            yield futures[future], future.result()


def _describe(result: PointResult) -> str:
    if isinstance(result, SarplanError):
        return f"failed: {result.title}: {result.detail}"
    if result.feasible:
        proven = "" if result.fleet_size_proven_minimal else " (not proven minimal)"
        return f"{result.fleet_size} robot(s){proven}, {result.status}"
    return f"{result.status}: no fleet up to {result.total_fleet_size} meets the target"


def _cell(value: JsonValue) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_cell(v) for v in value) + "]"
    if isinstance(value, dict):
        return str(value.get("name", json.dumps(value)))
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def format_table(table: StudyTable) -> str:
    """The study's rows as a text table: index, each varied key, then the outcome."""
    head = ["#", *table.parameters, "status", "fleet", "proven", "completion s", "explored %"]
    rows = []
    for row in table.rows:
        status = row.plan_status or row.status
        rows.append(
            [
                str(row.index),
                *(_cell(row.parameters[key]) for key in table.parameters),
                status,
                "-" if row.fleet_size is None else str(row.fleet_size),
                "-" if row.fleet_size is None else ("yes" if row.fleet_size_proven_minimal else "no"),
                "-" if row.completion_s is None else f"{row.completion_s:g}",
                "-" if row.explored_percent is None else f"{row.explored_percent:.1f}",
            ]
        )
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = [
        "  ".join(
            text.rjust(w) if i == 0 else text.ljust(w)
            for i, (text, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in [head, *rows]
    ]
    return "\n".join(line.rstrip() for line in lines)


def _write_figures(table: StudyTable, directory: str) -> None:
    """Every figure of the study in every format (fleet_size-<key>.svg, ..., curves.png)."""
    from app.planner.output.study_figures import FIGURE_FORMATS, render, study_figure  # matplotlib: slow

    folder = Path(directory)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name in table.figures:
            figure = study_figure(table, name)
            for fmt in FIGURE_FORMATS:
                (folder / f"{name}.{fmt}").write_bytes(render(figure, fmt))
    except OSError as exc:
        raise SystemExit(f"sarplan: {directory}: cannot write the figures ({exc.strerror})") from None
    print(f"Figures written to {directory}")


def run(args: argparse.Namespace) -> int:
    """Exit 0 when every point has a plan (an infeasible point's plan says so), 1 when some point
    failed (each row says why) or a file cannot be written, 2 for an invalid study (each problem
    named by its place in the request, as POST /studies names it)."""
    try:
        data = json.loads(Path(args.study).read_text())
    except FileNotFoundError:
        raise SystemExit(f"sarplan: {args.study}: no such file") from None
    except json.JSONDecodeError as exc:
        raise SystemExit(f"sarplan: {args.study}: not valid JSON ({exc})") from None
    try:
        study = _validated(data)
    except InvalidScenarioError as exc:
        _print_issues(args.study, exc.issues)
        return 2
    total = len(study.points)
    print(
        f"Study {study.name}: {total} point(s), {min(args.jobs, total)} at a time",
        file=sys.stderr,
        flush=True,
    )
    outcomes: list[PointOutcome | None] = [None] * total
    started = time.perf_counter()
    for done, (index, result) in enumerate(_results(study, args.jobs, args.time_budget_s), start=1):
        outcomes[index] = (
            PointOutcome.failed(result) if isinstance(result, SarplanError) else PointOutcome.planned(result)
        )
        print(f"  [{done}/{total}] point {index}: {_describe(result)}", file=sys.stderr, flush=True)
    table = study_table(study, [o for o in outcomes if o is not None])
    print(format_table(table))
    print(f"Planning time: {time.perf_counter() - started:.1f} s")
    if args.out:
        try:
            Path(args.out).write_text(table.model_dump_json(indent=2, by_alias=True))
        except OSError as exc:
            raise SystemExit(f"sarplan: {args.out}: cannot write the study ({exc.strerror})") from None
        print(f"Study written to {args.out}")
    if args.plot:
        _write_figures(table, args.plot)
    return 0 if table.progress.failed == 0 else 1
