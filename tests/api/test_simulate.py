"""``sarplan simulate`` against a real ``sarplan serve``: an accelerated exercise (time_scale
50) with a robot lost at 40 s raises the lost alert for that robot at that time, suggests a
replan, and the reports the simulator sent are all stored, each robot's in time order."""

from __future__ import annotations

import subprocess
import sys

from tests.api.test_events import _planned
from tests.faults.procs import REPO, ApiServer


def test_a_simulated_exercise_with_a_lost_robot(server: ApiServer) -> None:
    with server.client(timeout_s=60) as client:
        mission_id, plan = _planned(client)
        execution = client.post(f"/missions/{mission_id}/executions", json={"time_scale": 50}).json()
        eid = execution["id"]
        lost = plan["robots"][0]["robot_id"]
        done = subprocess.run(
            [sys.executable, "-m", "app.cli", "simulate", eid, "--url", server.base_url,
             "--every-s", "10", "--lose", f"{lost}@40", "--position-noise-m", "0.5"],
            cwd=REPO, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert "alert lost" in done.stdout
        now = client.get(f"/executions/{eid}").json()
        alerts = {(a["kind"], a["robot_id"]): a for a in now["alerts"]}
        assert alerts[("lost", lost)]["t_s"] == 40.0
        assert now["replan_suggested"] is True
        reports = client.get(f"/executions/{eid}/reports", params={"limit": 5000}).json()["items"]
        sent = int(done.stdout.strip().splitlines()[-1].split()[2])
        assert len(reports) == sent
        mine = [r for r in reports if r["robot_id"] == lost]
        assert mine[-1]["state"] == "lost" and mine[-1]["t_s"] == 40.0
        assert [r["t_s"] for r in mine] == sorted(r["t_s"] for r in mine)
