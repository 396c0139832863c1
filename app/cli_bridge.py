"""``sarplan bridge mqtt``: robots that speak VDA 5050 v2 over MQTT, posted to an execution as
field reports (:mod:`app.planner.execution.vda5050` translates).

    sarplan bridge mqtt --broker mqtt://host:1883 --map robots.json --execution E [--interface uagv]

It subscribes to ``{interface}/v2/+/+/state`` and ``{interface}/v2/+/+/connection``. The
mapping file ties each robot to its id in the plan: ``{"robots": {"<manufacturer>/<serial>": 1,
...}}`` (a key without a manufacturer, ``"<serial>"``, matches any). A state becomes a report,
posted in batches (what arrived while the last batch was sent); a connection message OFFLINE or
CONNECTIONBROKEN (the last will a robot leaves with the broker) is posted to the execution's
connection endpoint, which raises the robot's silent alert at once. A 429 or 503, or a service
that cannot be reached, is waited out and the batch sent again (reports are idempotent), so
nothing read is lost while the bridge runs; a 422 (a report the plan rules out) is logged with
the fields it names, and the batch is sent again without the reports named.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import queue
import sys
import threading
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import httpx
import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

from app.cli_http import send_until_answered
from app.planner.execution.vda5050 import BROKEN, NotAState, report_of_state, topic_key

log = logging.getLogger("sarplan.bridge")
BATCH = 500


def add_parser(sub: Any) -> None:
    p = sub.add_parser("bridge", help="bridge robots' VDA 5050 MQTT messages to an execution's reports")
    bridges = p.add_subparsers(dest="bridge", required=True)
    m = bridges.add_parser("mqtt", help="subscribe to VDA 5050 v2 state and connection topics")
    m.add_argument("--broker", required=True, help="mqtt://host:port")
    m.add_argument(
        "--map", required=True, type=Path, help='JSON: {"robots": {"<manufacturer>/<serial>": id}}'
    )
    m.add_argument("--execution", required=True, help="the execution the robots report to")
    m.add_argument("--interface", default="uagv", help="the VDA 5050 interface name (first topic level)")
    m.add_argument(
        "--url", default=os.environ.get("SARPLAN_URL", "http://127.0.0.1:8000"), help="the service"
    )
    m.add_argument(
        "--key", default=os.environ.get("SARPLAN_API_KEY"), help="a robot key (default $SARPLAN_API_KEY)"
    )
    m.set_defaults(func=run)


def load_map(path: Path) -> dict[str, int]:
    try:
        document = json.loads(path.read_text())
        robots = document["robots"]
        if not isinstance(robots, dict) or not all(isinstance(v, int) and v >= 1 for v in robots.values()):
            raise ValueError('"robots" must map "<manufacturer>/<serial>" to robot ids (integers from 1)')
        return {str(k): int(v) for k, v in robots.items()}
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(f"sarplan bridge: {path}: {exc}") from None


class Bridge:
    def __init__(self, args: argparse.Namespace) -> None:
        self.robots = load_map(args.map)
        self.execution = args.execution
        self.interface = args.interface
        headers = {"Authorization": f"Bearer {args.key}"} if args.key else {}
        self.http = httpx.Client(base_url=args.url, headers=headers, timeout=30)
        self.inbox: queue.Queue[tuple[str, dict[str, Any]]] = queue.Queue()
        self.stop = threading.Event()
        broker = urlparse(args.broker)
        self.mqtt = mqtt.Client(CallbackAPIVersion.VERSION2, client_id=f"sarplan-bridge-{os.getpid()}")
        self.mqtt.on_connect = self._on_connect
        self.mqtt.on_message = self._on_message
        self.mqtt.connect(broker.hostname or "127.0.0.1", broker.port or 1883)

    def robot_id(self, manufacturer: str, serial: str) -> int | None:
        return self.robots.get(f"{manufacturer}/{serial}", self.robots.get(serial))

    def _on_connect(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, properties: Any
    ) -> None:
        for kind in ("state", "connection"):
            client.subscribe(f"{self.interface}/v2/+/+/{kind}", qos=1)
        print("sarplan bridge: subscribed", flush=True)

    def _on_message(self, client: mqtt.Client, userdata: Any, message: mqtt.MQTTMessage) -> None:
        key = topic_key(message.topic)
        if key is None:
            return
        manufacturer, serial, kind = key
        robot = self.robot_id(manufacturer, serial)
        if robot is None:
            log.warning("no robot id for %s/%s in the map: ignored", manufacturer, serial)
            return
        try:
            payload = json.loads(message.payload)
        except ValueError:
            log.warning("%s: not JSON, ignored", message.topic)
            return
        if kind == "state":
            try:
                self.inbox.put(("report", report_of_state(payload, robot)))
            except NotAState as exc:
                log.warning("%s: %s", message.topic, exc)
        elif kind == "connection" and payload.get("connectionState") in BROKEN:
            self.inbox.put(
                ("connection", {"robot_id": robot, "connection_state": payload["connectionState"]})
            )

    def post(self, path: str, body: Any) -> httpx.Response | None:
        """POST until the service answers other than 429/503 or the bridge stops."""
        return send_until_answered(self.http, "POST", path, body, say=log.warning, stop=self.stop)

    def send_reports(self, reports: list[dict[str, Any]]) -> None:
        path = f"/executions/{self.execution}/reports"
        while reports:
            response = self.post(path, {"reports": reports})
            if response is None:
                return
            if response.status_code == 422:
                named = {int(e["pointer"].split("/")[2]) for e in response.json().get("errors", []) if
                         e.get("pointer", "").startswith("/reports/")}  # fmt: skip
                for e in response.json().get("errors", []):
                    log.warning("report refused: %s: %s", e.get("pointer"), e.get("detail"))
                if not named:
                    return
                reports = [r for i, r in enumerate(reports) if i not in named]
                continue
            if response.status_code >= 400:
                log.warning("reports refused: %s %s", response.status_code, response.text[:300])
            else:
                for alert in response.json().get("alerts", []):
                    print(f"alert {alert['kind']}: {alert['reason']}", flush=True)
            return

    def run(self) -> None:
        self.mqtt.loop_start()
        try:
            while not self.stop.is_set():
                try:
                    first = self.inbox.get(timeout=0.5)
                except queue.Empty:
                    continue
                items = [first]
                while len(items) < BATCH:
                    try:
                        items.append(self.inbox.get_nowait())
                    except queue.Empty:
                        break
                reports = [body for kind, body in items if kind == "report"]
                if reports:
                    self.send_reports(reports)
                for kind, body in items:
                    if kind == "connection":
                        response = self.post(f"/executions/{self.execution}/connection", body)
                        if response is not None and response.status_code == 200:
                            for alert in response.json():
                                print(f"alert {alert['kind']}: {alert['reason']}", flush=True)
        finally:
            self.mqtt.loop_stop()
            self.mqtt.disconnect()


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(message)s")
    bridge = Bridge(args)
    try:
        bridge.run()
    except KeyboardInterrupt:
        bridge.stop.set()
    return 0
