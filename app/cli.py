"""The ``sarplan`` command line: plan or replan a scenario, plan a study, export a plan, list
profiles, run the service or a worker, manage API keys."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from pydantic import ValidationError

from app import cli_bridge, cli_simulate, cli_study
from app.planner import (
    EXPORT_FORMATS,
    InvalidScenarioError,
    Plan,
    PlanningTimeLimit,
    SarplanError,
    SearchProgress,
    builtin_profiles,
    parse_replan,
    parse_scenario,
    plan_mission,
    plan_to_geojson,
    replan_mission,
)


def _load_json(path: str) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise SystemExit(f"sarplan: {path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise SystemExit(f"sarplan: {path}: not valid JSON ({exc})") from None


def _progress(event: SearchProgress) -> None:
    if event.trying_fleet_size is not None:
        print(f"  trying {event.trying_fleet_size} robot(s)...", file=sys.stderr, flush=True)
        return
    if event.trials:
        t = event.trials[-1]
        what = f"R={t.fleet_size}" if t.composition is None else f"mix {t.composition}"
        print(f"  {what}: {t.outcome} ({t.solve_time_s:.2f} s)", file=sys.stderr, flush=True)


def _summary(plan: Plan) -> str:
    g = plan.grid
    lines = [
        f"Scenario {plan.scenario_name}: {g.cols} x {g.rows} cells of {g.cell_size_m:g} m, "
        f"{g.free_cells} free, {g.required_cells} required (ERR {plan.exploration_rate:.0%}), "
        f"{g.instants} instants of {g.epoch_s:g} s, profile {', '.join(p.name for p in plan.profiles)}",
        f"Status: {plan.status}",
        plan.message,
    ]
    if plan.feasible:
        lines.append(
            f"Fleet size: {plan.fleet_size}"
            + ("" if plan.fleet_size_proven_minimal else f" (lower bound {plan.fleet_size_lower_bound})")
        )
        lines.append(
            f"Completion: {plan.completion_epochs} epochs ({plan.completion_s:g} s), "
            f"lower bound {plan.completion_lower_bound_epochs} epochs"
        )
    lines.append(
        f"Explored by t_N: {plan.explored_cells} cells, {plan.explored_area_m2:g} m2, "
        f"{plan.explored_fraction:.1%}"
    )
    lines.append("")
    lines.append(f"{'R':>3}  {'outcome':<20} {'completion':>10}  {'time s':>8}  reason")
    for t in plan.trials:
        completion = "-" if t.completion_epochs is None else str(t.completion_epochs)
        lines.append(
            f"{t.fleet_size:>3}  {t.outcome:<20} {completion:>10}  {t.solve_time_s:>8.2f}  {t.reason}"
        )
    for robot in plan.robots:
        lines.append(
            f"robot {robot.robot_id}: {robot.cells_explored} cells explored, "
            f"{robot.energy_used_j:.0f} J used, {robot.battery_j[-1]:.0f} J left"
        )
    lines.append(f"Planning time: {plan.wall_time_s:.2f} s")
    if plan.time_limit_reached:
        lines.append("The time budget was reached before the search finished.")
    return "\n".join(lines)


T = TypeVar("T")


def _guarded(what: str, source: str, call: Callable[[], T]) -> T | int:
    """What ``call`` returns, or the exit status after saying why it failed: 2 for bad input
    (each field with its reason), 3 when the time budget ended the search without a plan, 1 for
    any other error."""
    try:
        return call()
    except InvalidScenarioError as exc:
        print(f"sarplan: invalid {what} {source}:", file=sys.stderr)
        for issue in exc.issues:
            print(f"  {issue.field}: {issue.message}", file=sys.stderr)
        return 2
    except PlanningTimeLimit as exc:  # no plan within the budget: like no plan at all
        print(f"sarplan: {exc.title}: {exc.detail}", file=sys.stderr)
        for t in exc.trials:
            print(f"  R={t.fleet_size}: {t.outcome} ({t.reason})", file=sys.stderr)
        return 3
    except SarplanError as exc:
        print(f"sarplan: {exc.title}: {exc.detail}", file=sys.stderr)
        return 1


def _deadline(args: argparse.Namespace) -> float | None:
    return None if args.time_budget_s is None else time.monotonic() + args.time_budget_s


def _write_plan(plan: Plan, out: str | None) -> None:
    if out:
        Path(out).write_text(plan.model_dump_json(indent=2))
        print(f"Plan written to {out}")


def _write_figures(plan: Plan, directory: str | None) -> None:
    """Every figure of the plan in every format (explored.svg, ..., battery.png) into ``directory``."""
    if not directory:
        return
    from app.planner.output.figures import FIGURE_FORMATS, FIGURE_NAMES, render_figure  # matplotlib: slow

    folder = Path(directory)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name in FIGURE_NAMES:
            for fmt in FIGURE_FORMATS:
                (folder / f"{name}.{fmt}").write_bytes(render_figure(plan, name, fmt))
    except OSError as exc:
        raise SystemExit(f"sarplan: {directory}: cannot write the figures ({exc.strerror})") from None
    print(f"Figures written to {directory}")


def _cmd_plan(args: argparse.Namespace) -> int:
    def run() -> tuple[Plan, dict[str, Any] | None]:
        scenario = parse_scenario(_load_json(args.scenario))
        print(f"Planning {scenario.name}...", file=sys.stderr, flush=True)
        plan = plan_mission(scenario, on_progress=_progress, deadline=_deadline(args))
        return plan, plan_to_geojson(plan, scenario) if args.geojson else None

    result = _guarded("scenario", args.scenario, run)
    if isinstance(result, int):
        return result
    plan, geojson = result
    print(_summary(plan))
    _write_plan(plan, args.out)
    _write_figures(plan, args.plot)
    if geojson is not None:
        Path(args.geojson).write_text(json.dumps(geojson, indent=2))
        print(f"GeoJSON written to {args.geojson}")
    return 0 if plan.feasible else 3


def _load_plan(path: str) -> tuple[Plan, dict[str, Any]] | int:
    """The plan in ``path`` and the scenario it carries, or exit status 2 when it is not a plan
    or was written before plans carried their scenario."""
    try:
        plan = Plan.model_validate(_load_json(path))
    except ValidationError as exc:
        print(f"sarplan: {path} is not a plan: {exc.errors()[0]['msg']}", file=sys.stderr)
        return 2
    if plan.scenario is None:
        print(
            f"sarplan: {path} does not carry its scenario (plan it again with this version)", file=sys.stderr
        )
        return 2
    return plan, plan.scenario


def _cmd_replan(args: argparse.Namespace) -> int:
    """Plan the rest of a plan's horizon from a field report (the plan carries its scenario)."""
    loaded = _load_plan(args.plan)
    if isinstance(loaded, int):
        return loaded
    parent, scenario_doc = loaded

    def run() -> Plan:
        scenario = parse_scenario(scenario_doc)
        request = parse_replan(_load_json(args.state))
        print(f"Replanning {scenario.name} from {request.elapsed_s:g} s...", file=sys.stderr, flush=True)
        return replan_mission(scenario, parent, request, on_progress=_progress, deadline=_deadline(args))

    plan = _guarded("replan", args.state, run)
    if isinstance(plan, int):
        return plan
    print(_summary(plan))
    if plan.replan is not None:
        r = plan.replan
        print(
            f"Continuing: {r.continuing or '-'}; added: {r.added or '-'}; lost: {r.lost or '-'}", flush=True
        )
    _write_plan(plan, args.out)
    _write_figures(plan, args.plot)
    return 0 if plan.feasible else 3


def _cmd_export(args: argparse.Namespace) -> int:
    """Write a plan file in one of the export formats, from the scenario it carries."""
    loaded = _load_plan(args.plan)
    if isinstance(loaded, int):
        return loaded
    plan, scenario_doc = loaded
    fmt = EXPORT_FORMATS[args.format]

    def run() -> str:
        return fmt.render(plan, parse_scenario(scenario_doc))

    text = _guarded("plan", args.plan, run)
    if isinstance(text, int):
        return text
    if args.out:
        Path(args.out).write_text(text)
        print(f"{fmt.title} written to {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def _cmd_profiles(args: argparse.Namespace) -> int:
    profiles = builtin_profiles()
    if args.json:
        print(json.dumps([p.model_dump(exclude_none=True) for p in profiles.values()], indent=2))
        return 0
    print(
        f"{'name':<12} {'rx W':>7} {'tx W':>7} {'sens W':>7} {'idle W':>7} "
        f"{'battery kJ':>11} {'vmax':>5}  motion W@m/s"
    )
    for p in profiles.values():
        motion = ", ".join(f"{w:g}@{v:g}" for v, w in p.motion_w_at_mps)
        print(
            f"{p.name:<12} {p.rx_w:>7g} {p.tx_w:>7g} {p.sensing_w:>7g} {p.idle_w:>7g} "
            f"{p.battery_j / 1000:>11g} {p.max_speed_mps:>5g}  {motion}"
        )
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    from app.api.server import serve
    from app.services.access import StartupRefused

    try:
        serve(host=args.host, port=args.port, workers=args.workers)
    except StartupRefused as exc:
        print(f"sarplan serve: {exc.detail}", file=sys.stderr)
        return 2
    return 0


def _keys_engine() -> Any:
    """The service database's engine, migrated first (``keys`` works on a fresh database)."""
    from app.config import get_settings
    from app.db.engine import make_engine
    from app.db.migrate import upgrade

    settings = get_settings()
    upgrade(settings.database_url, migrations_dir=settings.migrations_dir)
    return make_engine(settings.database_url)


def _cmd_keys_create(args: argparse.Namespace) -> int:
    from app.services.keys import create_key

    engine = _keys_engine()
    try:
        created = create_key(engine, tenant=args.tenant, role=args.role, label=args.label)
    except InvalidScenarioError as exc:
        for issue in exc.issues:
            print(f"sarplan keys create: --{issue.field}: {issue.message}", file=sys.stderr)
        return 2
    finally:
        engine.dispose()
    info = created.info
    print(created.key)
    print(
        f"key {info.id} ({info.prefix}...) for tenant {info.tenant!r}, role {info.role.value}: "
        "shown once, store it now; only its hash is kept",
        file=sys.stderr,
    )
    return 0


def _cmd_keys_list(args: argparse.Namespace) -> int:
    from app.services.keys import list_keys

    engine = _keys_engine()
    try:
        keys = list_keys(engine)
    finally:
        engine.dispose()
    if args.json:
        rows = [
            {
                "id": k.id,
                "tenant": k.tenant,
                "role": k.role.value,
                "label": k.label,
                "prefix": k.prefix,
                "created_at": k.created_at.isoformat(),
                "revoked_at": k.revoked_at.isoformat() if k.revoked_at else None,
            }
            for k in keys
        ]
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'id':>4}  {'prefix':<19} {'tenant':<20} {'role':<8} {'created (UTC)':<19}  {'state':<8} label")
    for k in keys:
        state = "revoked" if k.revoked_at else "active"
        created = k.created_at.strftime("%Y-%m-%d %H:%M:%S")
        print(
            f"{k.id:>4}  {k.prefix + '...':<19} {k.tenant:<20} {k.role.value:<8} {created:<19}  "
            f"{state:<8} {k.label or ''}"
        )
    return 0


def _cmd_keys_revoke(args: argparse.Namespace) -> int:
    from app.services.errors import NotFoundError
    from app.services.keys import revoke_key

    engine = _keys_engine()
    try:
        info = revoke_key(engine, args.id)
    except NotFoundError as exc:
        print(f"sarplan keys revoke: {exc.detail}", file=sys.stderr)
        return 2
    finally:
        engine.dispose()
    print(f"key {info.id} ({info.prefix}...) of tenant {info.tenant!r} is revoked")
    return 0


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, not {text}")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def _cmd_worker(args: argparse.Namespace) -> int:
    from app.config import get_settings
    from app.services.worker_cmd import worker_argv

    try:
        argv = worker_argv(get_settings(), concurrency=args.concurrency, nodename=args.name)
    except ValueError as exc:
        print(f"sarplan worker: {exc}", file=sys.stderr)
        return 2
    os.execvp(argv[0], argv)


PLOT_HELP = "write the plan's figures here (explored and battery, SVG and PNG; DIR is created if missing)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sarplan", description="Search-and-rescue fleet mission planner")
    sub = parser.add_subparsers(dest="command", required=True)
    p_plan = sub.add_parser("plan", help="plan a scenario file and print a summary")
    p_plan.add_argument("scenario", help="scenario JSON file")
    p_plan.add_argument("--out", help="write the plan JSON here")
    p_plan.add_argument("--geojson", help="write the plan GeoJSON here (needs a georeferenced area)")
    p_plan.add_argument("--plot", metavar="DIR", help=PLOT_HELP)
    p_plan.add_argument(
        "--time-budget-s",
        type=_positive_float,
        default=None,
        help="wall-clock budget of the whole search (default: none; work limits bound it)",
    )
    p_plan.set_defaults(func=_cmd_plan)
    p_replan = sub.add_parser("replan", help="plan the rest of a plan's horizon from a field report")
    p_replan.add_argument("plan", help="plan JSON file (from sarplan plan --out or the service)")
    p_replan.add_argument(
        "state", help="field report JSON: elapsed_s, robots, explored_cells, reinforcements"
    )
    p_replan.add_argument("--out", help="write the new plan JSON here")
    p_replan.add_argument("--plot", metavar="DIR", help=PLOT_HELP)
    p_replan.add_argument(
        "--time-budget-s",
        type=_positive_float,
        default=None,
        help="wall-clock budget of the whole search (default: none; work limits bound it)",
    )
    p_replan.set_defaults(func=_cmd_replan)
    p_export = sub.add_parser("export", help="write a plan in another format: " + ", ".join(EXPORT_FORMATS))
    p_export.add_argument(
        "plan", help="plan JSON file (from sarplan plan --out, sarplan replan --out or the service)"
    )
    p_export.add_argument(
        "--format",
        required=True,
        choices=list(EXPORT_FORMATS),
        help="; ".join(f"{f.name}: {f.summary}" for f in EXPORT_FORMATS.values()),
    )
    p_export.add_argument("--out", help="write it here (default: standard output)")
    p_export.set_defaults(func=_cmd_export)
    cli_study.add_parser(sub, _positive_int, _positive_float)
    cli_simulate.add_parser(sub, _positive_float)
    cli_bridge.add_parser(sub)
    p_prof = sub.add_parser("profiles", help="list the built-in energy profiles")
    p_prof.add_argument("--json", action="store_true", help="print them as JSON")
    p_prof.set_defaults(func=_cmd_profiles)
    p_serve = sub.add_parser("serve", help="apply migrations and start the API")
    p_serve.add_argument("--host", default="127.0.0.1")
    p_serve.add_argument("--port", type=int, default=8000)
    p_serve.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="API processes sharing the port (default SARPLAN_API_WORKERS, 1; more need a broker)",
    )
    p_serve.set_defaults(func=_cmd_serve)
    p_worker = sub.add_parser("worker", help="start a Celery worker with the service settings")
    p_worker.add_argument(
        "--concurrency",
        type=_positive_int,
        default=None,
        help="planning processes of this worker (default SARPLAN_WORKER_CONCURRENCY, 1)",
    )
    p_worker.add_argument(
        "--name",
        default=None,
        help="the worker's Celery node name, unique per worker (%%h is the host's name; "
        "default sarplan-<pid>-<random>@%%h)",
    )
    p_worker.set_defaults(func=_cmd_worker)
    p_keys = sub.add_parser("keys", help="create, list and revoke API keys (migrates the database first)")
    keys_sub = p_keys.add_subparsers(dest="keys_command", required=True)
    p_create = keys_sub.add_parser("create", help="create a key and print it (shown once)")
    p_create.add_argument("--tenant", required=True, help="tenant the key acts for (created if new)")
    p_create.add_argument("--role", required=True, choices=["viewer", "operator", "admin", "robot"])
    p_create.add_argument("--label", default=None, help="what the key is for (shown in listings)")
    p_create.set_defaults(func=_cmd_keys_create)
    p_list = keys_sub.add_parser("list", help="list every key (never the keys themselves)")
    p_list.add_argument("--json", action="store_true", help="print them as JSON")
    p_list.set_defaults(func=_cmd_keys_list)
    p_revoke = keys_sub.add_parser("revoke", help="revoke a key by its id")
    p_revoke.add_argument("id", type=int)
    p_revoke.set_defaults(func=_cmd_keys_revoke)
    args = parser.parse_args(argv)
    result: int = args.func(args)
    return result


if __name__ == "__main__":
    sys.exit(main())
