"""The VDA 5050 bridge against a real Mosquitto broker (started on a port of its own) and a real
``sarplan serve``: the simulator publishes each robot's state over MQTT, the bridge posts them as
reports, and a lost robot's CONNECTIONBROKEN (its last will) raises its silent alert at once."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from app.planner.execution.vda5050 import report_of_state, topic_key
from tests.api.test_events import _planned
from tests.faults.procs import REPO, ApiServer, free_port


@pytest.fixture
def mosquitto(tmp_path: Path) -> Iterator[str]:
    binary = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    port = free_port()
    config = tmp_path / "mosquitto.conf"
    config.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\n")
    process = subprocess.Popen(
        [binary, "-c", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        import socket

        for _ in range(100):
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        yield f"mqtt://127.0.0.1:{port}"
    finally:
        process.terminate()
        process.wait(timeout=10)


def test_a_vda5050_state_is_a_report() -> None:
    assert topic_key("uagv/v2/acme/AGV-7/state") == ("acme", "AGV-7", "state")
    assert topic_key("uagv/v1/acme/AGV-7/state") is None
    message = {
        "headerId": 12,
        "timestamp": "2026-05-01T08:00:05Z",
        "agvPosition": {"x": 12.5, "y": 3.0, "theta": 0.1, "mapId": "m"},
        "batteryState": {"batteryCharge": 77.5},
        "driving": True,
        "errors": [{"errorType": "motor", "errorLevel": "FATAL", "errorDescription": "left wheel"}],
    }
    report = report_of_state(message, 3)
    assert report["robot_id"] == 3 and report["seq"] == 12 and report["battery"] == {"percent": 77.5}
    assert (report["x_m"], report["y_m"]) == (12.5, 3.0)
    assert report["state"] == "error" and report["errors"][0]["level"] == "fatal"


def test_the_simulator_over_mqtt_through_the_bridge(
    patient_server: ApiServer, mosquitto: str, tmp_path: Path
) -> None:
    server = patient_server
    with server.client(timeout_s=60) as client:
        mission_id, plan = _planned(client)
        eid = client.post(f"/missions/{mission_id}/executions", json={"time_scale": 50}).json()["id"]
        robots = [r["robot_id"] for r in plan["robots"]]
        mapping = tmp_path / "robots.json"
        mapping.write_text(json.dumps({"robots": {f"sarplan-sim/robot-{r}": r for r in robots}}))
        bridge = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "bridge", "mqtt", "--broker", mosquitto, "--map", str(mapping),
             "--execution", eid, "--url", server.base_url],
            cwd=REPO, stdout=subprocess.PIPE, stderr=(tmp_path / "bridge.log").open("wb"), text=True,
        )  # fmt: skip
        try:
            assert bridge.stdout is not None
            assert "subscribed" in bridge.stdout.readline()
            lost = robots[0]
            done = subprocess.run(
                [sys.executable, "-m", "app.cli", "simulate", eid, "--url", server.base_url,
                 "--mqtt", mosquitto, "--every-s", "10", "--lose", f"{lost}@40"],
                cwd=REPO, capture_output=True, text=True, timeout=300,
            )  # fmt: skip
            assert done.returncode == 0, done.stderr
            published = int(done.stdout.strip().splitlines()[-1].split()[2])
            states = published - 1  # the lost robot's last message is its connection, not a state
            deadline = time.monotonic() + 120  # the bridge posts as messages come; wait for it to catch up
            while time.monotonic() < deadline:
                now = client.get(f"/executions/{eid}").json()
                silent = [a for a in now["alerts"] if a["kind"] == "silent" and a["robot_id"] == lost]
                if now["report_count"] >= states and silent:
                    break
                time.sleep(0.5)
            assert now["report_count"] == states, (
                now["report_count"],
                states,
                (tmp_path / "bridge.log").read_text(),
            )
            assert "CONNECTIONBROKEN" in silent[0]["reason"]
            mine = client.get(f"/executions/{eid}/reports", params={"robot": lost, "limit": 5000}).json()[
                "items"
            ]
            assert mine and max(r["t_s"] for r in mine) < 40.0
        finally:
            bridge.terminate()
            bridge.wait(timeout=10)
