"""``sarplan simulate EXECUTION_ID``: play an execution's plan through the reports API the way
robots in the field would (:mod:`app.planner.execution.simulate`), with faults from the command
line, at the execution's own clock (its ``time_scale``: start the execution with
``"time_scale": 20`` for an exercise twenty times faster than real time).

Every ``--every-s`` execution seconds it posts one batch with every robot's report (report
number = the tick), resends a batch the service answered 429 or 503 after its Retry-After (the
reports are idempotent), follows a replan the execution adopts, and stops after the plan's last
instant, when the execution ends, or at ``--until-s``. It needs a key that may read the
execution and post reports: an operator's (or none while the service runs open).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Mapping
from datetime import datetime, timedelta
from typing import Any
from urllib.parse import urlparse

import httpx
import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

from app.cli_http import send_until_answered
from app.planner import Plan
from app.planner.execution.field import capacities_j
from app.planner.execution.simulate import Faults, SimulatedFleet
from app.planner.execution.vda5050 import connection_message, state_of_report


def _robot_at(text: str) -> tuple[int, float]:
    robot, sep, at = text.partition("@")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: give ROBOT@SECONDS, e.g. 2@300")
    return int(robot), float(at)


def _robot_factor(text: str) -> tuple[int, float]:
    robot, sep, factor = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: give ROBOT:FACTOR, e.g. 3:1.3 (30 %% faster)")
    return int(robot), float(factor)


def add_parser(sub: Any, positive_float: Callable[[str], float]) -> None:
    p = sub.add_parser("simulate", help="play an execution's plan through the reports API, with faults")
    p.add_argument("execution_id")
    p.add_argument(
        "--url", default=os.environ.get("SARPLAN_URL", "http://127.0.0.1:8000"), help="the service"
    )
    p.add_argument(
        "--key", default=os.environ.get("SARPLAN_API_KEY"), help="API key (default $SARPLAN_API_KEY)"
    )
    p.add_argument("--every-s", type=positive_float, default=1.0, help="execution seconds between reports")
    p.add_argument("--position-noise-m", type=float, default=0.0, help="Gaussian position error [m]")
    p.add_argument(
        "--battery-noise", type=float, default=0.0, help="Gaussian charge error, share of capacity"
    )
    p.add_argument("--lose", type=_robot_at, action="append", default=[], metavar="ROBOT@S", help="lost at S")
    p.add_argument(
        "--silent", type=_robot_at, action="append", default=[], metavar="ROBOT@S", help="silent from S"
    )
    p.add_argument(
        "--drain",
        type=_robot_factor,
        action="append",
        default=[],
        metavar="ROBOT:F",
        help="F times the energy",
    )
    p.add_argument("--until-s", type=positive_float, default=None, help="stop at this execution time")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--mqtt",
        metavar="URL",
        default=None,
        help="publish VDA 5050 state messages to this broker (mqtt://host:port) instead of posting reports; "
        "a lost robot's connection goes CONNECTIONBROKEN",
    )
    p.add_argument("--interface", default="uagv", help="VDA 5050 interface name of the topics (with --mqtt)")
    p.add_argument("--manufacturer", default="sarplan-sim", help="VDA 5050 manufacturer (with --mqtt)")
    p.set_defaults(func=run)


class _Publisher:
    """Reports as VDA 5050 messages on MQTT: robot N is serial ``robot-N`` of the manufacturer."""

    def __init__(self, url: str, interface: str, manufacturer: str, t0: datetime, scale: float) -> None:
        broker = urlparse(url)
        self.client = mqtt.Client(CallbackAPIVersion.VERSION2, client_id=f"sarplan-sim-{os.getpid()}")
        self.client.connect(broker.hostname or "127.0.0.1", broker.port or 1883)
        self.client.loop_start()
        self.interface, self.manufacturer, self.t0, self.scale = interface, manufacturer, t0, scale

    def topic(self, robot_id: int, kind: str) -> str:
        return f"{self.interface}/v2/{self.manufacturer}/robot-{robot_id}/{kind}"

    def publish(self, reports: list[dict[str, Any]], capacities: Mapping[int, float]) -> None:
        for report in reports:
            rid = report["robot_id"]
            serial = f"robot-{rid}"
            if report["state"] == "lost":
                moment = self.t0 + timedelta(seconds=report["t_s"] / self.scale)
                body = connection_message(
                    self.manufacturer, serial, "CONNECTIONBROKEN", moment, report["seq"]
                )
                kind = "connection"
            else:
                body = state_of_report(
                    report, self.manufacturer, serial, self.t0, self.scale, capacities[rid]
                )
                kind = "state"
            self.client.publish(self.topic(rid, kind), json.dumps(body), qos=1).wait_for_publish(timeout=30)

    def close(self) -> None:
        self.client.loop_stop()
        self.client.disconnect()


class _Client:
    def __init__(self, url: str, key: str | None) -> None:
        headers = {"Authorization": f"Bearer {key}"} if key else {}
        self.http = httpx.Client(base_url=url, headers=headers, timeout=30)

    def get(self, path: str) -> Any:
        response = self._send("GET", path, None)
        return response.json()

    def post(self, path: str, body: Any) -> httpx.Response:
        return self._send("POST", path, body)

    def _send(self, method: str, path: str, body: Any) -> httpx.Response:
        response = send_until_answered(self.http, method, path, body, say=_say)
        assert response is not None  # no stop: it answers or the simulator waits on
        if response.status_code >= 400 and response.status_code != 409:
            raise SystemExit(f"sarplan simulate: {method} {path}: {response.status_code} {response.text}")
        return response


def _say(text: str) -> None:
    print(f"sarplan simulate: {text}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    client = _Client(args.url, args.key)
    execution = client.get(f"/executions/{args.execution_id}")
    plans = {execution["plan_mission_id"]: Plan.model_validate(client.get(execution["links"]["plan"]))}
    followed = execution["plan_mission_id"]
    faults = Faults(
        lost_at_s=dict(args.lose),
        silent_from_s=dict(args.silent),
        drain_factor=dict(args.drain),
        position_noise_m=args.position_noise_m,
        battery_noise=args.battery_noise,
    )
    fleet = SimulatedFleet(plans[followed], capacities_j(plans.values()), faults, seed=args.seed)
    t0 = datetime.fromisoformat(execution["started_at"])
    scale = float(execution["time_scale"])
    publisher = _Publisher(args.mqtt, args.interface, args.manufacturer, t0, scale) if args.mqtt else None
    tick = 0
    sent = 0
    while True:
        t_s = tick * args.every_s
        end = args.until_s if args.until_s is not None else fleet.end_s + 2 * fleet.plan.grid.epoch_s
        if t_s > end:
            break
        wait = t0.timestamp() + t_s / scale - time.time()
        if wait > 0:
            time.sleep(wait)
        reports = fleet.reports_at(t_s, tick + 1)
        if reports and publisher is not None:
            publisher.publish(reports, fleet.capacities_j)
            sent += len(reports)
        elif reports:
            response = client.post(f"/executions/{args.execution_id}/reports", {"reports": reports})
            if response.status_code == 409:
                print(f"sarplan simulate: {response.json().get('detail')}", file=sys.stderr)
                break
            sent += len(reports)
            for alert in response.json().get("alerts", []):
                print(f"t={t_s:.0f} s alert {alert['kind']}: {alert['reason']}")
        execution = client.get(f"/executions/{args.execution_id}")
        if execution["status"] != "active":
            break
        if execution["plan_mission_id"] != followed:
            followed = execution["plan_mission_id"]
            plans[followed] = Plan.model_validate(client.get(execution["links"]["plan"]))
            fleet.capacities_j = capacities_j(plans.values())
            fleet.follow(plans[followed])
            print(f"t={t_s:.0f} s following the plan of mission {followed}")
        tick += 1
    if publisher is not None:
        publisher.close()
    print(f"sarplan simulate: {sent} reports sent over {tick} ticks")
    return 0
