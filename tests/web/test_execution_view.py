"""An execution's live view in a real browser (Debian's Chromium, driven by Playwright) against
a real ``sarplan serve``: the plan's "Start execution" opens the view, ``sarplan simulate``
plays the plan with robot 2 lost at 30 s, and the view shows it as it happens (the trails, the
markers with the age of their reports, the lost alert and the replan suggestion); the alert is
acknowledged, "Replan from the field" shows the replan beside the plan followed, and once it
is adopted the view follows the new plan. Screenshots of each step go to the ``artifacts``
folder."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.conftest import FINISHED, small_scenario
from tests.faults.procs import REPO, clean_env
from tests.web.conftest import SERVER_SETTINGS, Service
from tests.web.test_dashboard import no_trouble, shot

pytestmark = pytest.mark.browser

LOST = 2
LOST_AT_S = 30
UNTIL_S = 50
TIME_SCALE = 4


def scenario() -> dict[str, Any]:
    """6 x 4 cells of 10 m: three wheeled robots of four explore 80 % by 70 s (TRT 90 s)."""
    return small_scenario(
        name="field exercise",
        area={"width_m": 60, "height_m": 40},
        exploration_rate=0.8,
        target_response_time_s=90,
        fleet={"profile": "wheeled", "available": 4},
    )


def planned(url: str) -> tuple[str, dict[str, Any]]:
    with httpx.Client(base_url=url, timeout=60) as client:
        mission_id = client.post("/missions", json=scenario()).json()["id"]
        with client.stream("GET", f"/missions/{mission_id}/events") as stream:
            for line in stream.iter_lines():  # each "mission" event's data is one line
                if line.startswith("data: ") and json.loads(line[6:])["status"] in FINISHED:
                    break
        plan = client.get(f"/missions/{mission_id}/plan").json()
    assert plan["fleet_size"] == 3, plan["message"]
    return mission_id, plan


@pytest.fixture(scope="module")
def field_service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """The service open on loopback, its silent-robot limit an hour: the simulated exercise
    stops at 50 s, and the robots' silence after it is not what this test is about."""
    tmp = tmp_path_factory.mktemp("dashboard-field")
    env = clean_env(
        {
            "SARPLAN_DATABASE_URL": f"sqlite:///{tmp / 'field.db'}",
            "SARPLAN_EXECUTION_SILENT_AFTER_S": "3600",
            **SERVER_SETTINGS,
        }
    )
    service = Service(tmp, "field", env)
    service.server.start()
    try:
        yield service
    finally:
        service.server.stop()


def test_a_lost_robot_an_alert_a_replan_adopted(page: Page, field_service: Service, artifacts: Path) -> None:
    open_service = field_service
    mission_id, plan = planned(open_service.url)
    page.goto(f"{open_service.url}/#/missions/{mission_id}")
    expect(page.get_by_role("heading", name="In the field")).to_be_visible()
    expect(page.get_by_text("Not executed yet.")).to_be_visible()
    page.locator('.field[data-pointer="/time_scale"] input').fill(str(TIME_SCALE))
    shot(page, artifacts, "60-plan-before-execution")
    page.locator("#start-execution").click()
    expect(page).to_have_url(re.compile(r"#/executions/[0-9a-f-]{36}$"))
    execution_id = page.url.rsplit("/", 1)[1]
    expect(page.locator("#stream-state")).to_have_text(re.compile("live"))
    expect(page.locator("#following a[data-plan]")).to_have_attribute("data-plan", mission_id)
    expect(page.locator("#no-alerts")).to_be_visible()
    # The followed plan's paths, faint, one per robot.
    expect(page.locator("path.planned-path")).to_have_count(len(plan["robots"]))

    simulator = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "simulate", execution_id, "--url", open_service.url,
         "--every-s", "5", "--lose", f"{LOST}@{LOST_AT_S}", "--until-s", str(UNTIL_S)],
        cwd=REPO, env=open_service.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        lost = page.locator(f'li.alert[data-alert="lost"][data-robot="{LOST}"]')
        expect(lost).to_be_visible()
        expect(lost).to_contain_text(f"robot {LOST} at {LOST_AT_S} s")
        expect(page.locator("#replan-suggested")).to_be_visible()
        expect(page.locator(f'tr[data-robot="{LOST}"][data-state="lost"]')).to_be_visible()
        expect(page.locator(f".robot-icon-{LOST}")).to_contain_text("lost")
        # A trail per robot as reported, and a battery gauge per robot against the plan.
        expect(page.locator("path.trail")).to_have_count(len(plan["robots"]))
        expect(page.locator('[role="meter"]')).to_have_count(len(plan["robots"]))
        shot(page, artifacts, "61-execution-lost-robot")
        out, err = simulator.communicate(timeout=300)
    finally:
        if simulator.poll() is None:
            simulator.kill()
    assert simulator.returncode == 0, err
    sent = int(out.strip().splitlines()[-1].split()[2])
    expect(page.locator('[data-summary="reports"] dd')).to_have_text(str(sent))
    # The robots still going report their age; the explored share is counted from the reports.
    expect(page.locator(".robot-icon-1")).to_contain_text(re.compile(r"\d+ (s|min)"))
    expect(page.locator('[data-summary="explored"] dd')).not_to_contain_text("0.0 %")

    lost.get_by_role("button", name="Acknowledge").click()
    expect(lost).to_have_class(re.compile("acknowledged"))
    expect(lost).to_contain_text("Acknowledged by open")

    page.locator("#replan-from-field").click()
    compare = page.locator("#replan-compare")
    expect(compare).to_be_visible()
    expect(page.locator("#compare-old")).to_contain_text(mission_id[:8])
    expect(page.locator("#compare-new .mini-map")).to_be_visible()
    shot(page, artifacts, "62-replan-beside-the-plan")
    replan_id = page.locator("#compare-new a").first.get_attribute("href")
    assert replan_id is not None and mission_id not in replan_id
    replan_id = replan_id.rsplit("/", 1)[1]

    page.locator("#adopt-replan").click()
    expect(compare).to_be_hidden()
    expect(page.locator("#following a[data-plan]")).to_have_attribute("data-plan", replan_id)
    expect(page.locator("#following")).to_contain_text("replan 1")
    with httpx.Client(base_url=open_service.url, timeout=30) as client:
        replan = client.get(f"/missions/{replan_id}/plan").json()
        now = client.get(f"/executions/{execution_id}").json()
    assert now["plan_mission_id"] == replan_id
    # The view draws the new plan's paths: robot 2 is lost, so it has none of its own now.
    expect(page.locator("path.planned-path")).to_have_count(len(replan["robots"]))
    assert LOST not in [r["robot_id"] for r in replan["robots"]]  # lost robots are in no later plan
    expect(page.locator(f"path.planned-path-{LOST}")).to_have_count(0)
    # The lost alert came before the replan was adopted: it no longer suggests one. (Alerts
    # raised since may: the exercise's clock runs on after the simulator stopped at 50 s, and
    # the robots fall behind the new plan as it does, sooner on a busy machine.)
    assert not any("reported lost" in reason for reason in now["replan_reasons"]), now["replan_reasons"]
    expect(page.locator("#replan-suggested", has_text="reported lost")).to_have_count(0)
    shot(page, artifacts, "63-execution-follows-the-replan")
    no_trouble(page)
