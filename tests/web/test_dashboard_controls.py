"""The dashboard's other controls in a real browser against a real ``sarplan serve``: a polygon
area drawn around a typed origin, two launch points (one taking at most one robot), a mixed
fleet, the energy horizon chosen in the form, a running mission canceled from its page, and an
infeasible mission with its explanation ("What would meet the target"). Every step is a
screenshot in the ``artifacts`` folder.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.conftest import slow_scenario
from tests.web.conftest import WAIT_MS, Service
from tests.web.test_dashboard import click_map, fill, new_mission_form, no_trouble, shot

pytestmark = pytest.mark.browser


def plan_and_wait(page: Page, url: str) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """Submit the form, wait for the plan's map; the mission's id, plan and map documents."""
    page.get_by_role("button", name="Plan this mission").click()
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", "succeeded", timeout=WAIT_MS)
    expect(page.locator("#plan-map")).to_be_visible()
    mission_id = page.url.rsplit("/", 1)[1]
    plan = httpx.get(f"{url}/missions/{mission_id}/plan").json()
    doc = httpx.get(f"{url}/missions/{mission_id}/map").json()
    return mission_id, plan, doc


def path_vertices(page: Page, selector: str) -> int:
    """Vertices of an SVG path Leaflet drew (its move and line commands)."""
    d = page.locator(selector).first.get_attribute("d") or ""
    return len(re.findall(r"[ML]", d))


def test_a_polygon_area_around_a_typed_origin(page: Page, open_service: Service, artifacts: Path) -> None:
    new_mission_form(page, open_service.url)
    fill(page, "/name", "polygon area")
    page.locator('[data-tool="area-polygon"]').click()
    expect(page.get_by_role("button", name="Finish polygon")).to_be_visible()
    for fx, fy in ((0.25, 0.78), (0.78, 0.74), (0.72, 0.22), (0.3, 0.28)):
        click_map(page, "#draw-map", fx, fy)
    expect(page.locator("path.draw-area")).to_have_count(1)
    corners = page.locator('.field[data-pointer="/area/polygon"] output')
    drawn = re.findall(r"\(([-\d.]+), ([-\d.]+)\)", corners.inner_text())
    assert len(drawn) == 4, drawn
    page.get_by_role("button", name="Finish polygon").click()
    expect(page.get_by_role("button", name="Finish polygon")).to_have_count(0)
    # A start inside the polygon: the service's frame has its origin at the polygon's bounding
    # box's south-west corner, so the form moves the drawn start with it.
    page.locator('[data-tool="start"]').click()
    click_map(page, "#draw-map", 0.5, 0.5)
    start = [float(page.locator(f'.field[data-pointer="/start/{k}_m"] input').input_value()) for k in "xy"]
    fill(page, "/area/origin/lon", "11.3426")
    fill(page, "/area/origin/lat", "44.4949")
    shot(page, artifacts, "40-polygon-drawn")

    _, plan, doc = plan_and_wait(page, open_service.url)
    assert plan["status"] != "infeasible" and plan["feasible"], plan["message"]
    low = [min(float(p[k]) for p in drawn) for k in (0, 1)]
    cell = plan["grid"]["cell_size_m"]
    assert abs(plan["start"]["x_m"] - (start[0] - low[0])) <= cell / 2 + 0.5, (plan["start"], start, low)
    assert abs(plan["start"]["y_m"] - (start[1] - low[1])) <= cell / 2 + 0.5, (plan["start"], start, low)
    assert all(r["path"][0]["x_m"] == plan["start"]["x_m"] for r in plan["robots"])
    ring = plan["scenario"]["area"]["polygon"]["coordinates"][0]
    assert len(ring) == 5 and ring[0] == ring[-1]
    assert all(abs(lon - 11.3426) < 0.001 and abs(lat - 44.4949) < 0.001 for lon, lat in ring)
    # The map's outline is the drawn polygon: one ring of 4 corners (and the closing one).
    assert len(doc["area"]) == 1 and len(doc["area"][0]) == 1 and len(doc["area"][0][0]) == 5
    expect(page.locator("path.area-outline")).to_have_count(1)
    assert path_vertices(page, "path.area-outline") == 4
    robots = plan["robots"]
    assert len(robots) == plan["fleet_size"] == len(doc["robots"])
    expect(page.locator("path.robot-path")).to_have_count(len(robots))
    for robot in robots:
        expect(page.locator(f"path.robot-path-{robot['robot_id']}")).to_have_count(1)
    expect(page.locator(".robot-icon")).to_have_count(len(robots))
    shot(page, artifacts, "41-polygon-plan")
    no_trouble(page)


def test_two_launch_points_one_taking_one_robot(page: Page, open_service: Service, artifacts: Path) -> None:
    new_mission_form(page, open_service.url)
    fill(page, "/name", "two launch points")
    page.locator('[data-tool="launch"]').click()
    click_map(page, "#draw-map", 0.25, 0.75)
    click_map(page, "#draw-map", 0.75, 0.25)
    first, second = (page.locator(f'.field[data-pointer="/launch_points/{i}"]') for i in (0, 1))
    expect(second).to_be_visible()
    # Exact positions typed over the clicked ones; the first takes at most one robot.
    first.get_by_label("launch point 1 name").fill("gate")
    first.get_by_label("launch point 1 x").fill("5")
    first.get_by_label("launch point 1 y").fill("5")
    first.get_by_label("launch point 1 most robots").fill("1")
    second.get_by_label("launch point 2 name").fill("ridge")
    second.get_by_label("launch point 2 x").fill("45")
    second.get_by_label("launch point 2 y").fill("45")
    expect(page.locator("#draw-map .site-marker")).to_have_count(2)
    shot(page, artifacts, "42-launch-points-drawn")

    _, plan, doc = plan_and_wait(page, open_service.url)
    assert plan["feasible"], plan["message"]
    robots = plan["robots"]
    assert len(robots) == plan["fleet_size"] >= 2
    points = {p["name"]: p for p in plan["launch_points"]}
    assert set(points) == {"gate", "ridge"}
    assert points["gate"]["max_robots"] == 1 and points["gate"]["robots"] <= 1
    for name, point in points.items():
        assert point["robots"] == sum(r["launch_point"] == name for r in robots)
    assert [s["name"] for s in doc["sites"] if s["kind"] == "launch_point"] == ["gate", "ridge"]

    expect(page.locator("#plan-map .site-marker")).to_have_count(2)
    expect(page.locator("#plan-map .site-marker", has_text="gate")).to_have_count(1)
    expect(page.locator("#plan-map .site-marker", has_text="ridge")).to_have_count(1)
    summary = page.locator(".summary [data-summary='launch-points']")
    expect(summary).to_contain_text(f"gate: {points['gate']['robots']} of at most 1")
    expect(summary).to_contain_text(f"ridge: {points['ridge']['robots']}")
    for robot in robots:
        item = page.locator(f'.robot-legend li[data-robot="{robot["robot_id"]}"]')
        expect(item).to_contain_text(f"from {robot['launch_point']}")
    # At the first instant each robot is at its own launch point.
    page.locator("#instant").fill("1")
    positions = page.locator("table.positions td.position").all_inner_texts()
    expected = [f"{points[r['launch_point']]['x_m']:g}, {points[r['launch_point']]['y_m']:g}" for r in robots]
    assert positions == expected
    shot(page, artifacts, "43-launch-points-plan")
    no_trouble(page)


def test_a_mixed_fleet_chosen_in_the_form(page: Page, open_service: Service, artifacts: Path) -> None:
    new_mission_form(page, open_service.url)
    fill(page, "/name", "mixed fleet")
    page.get_by_label("a mix").check()
    entry = page.locator('.field[data-pointer="/fleet/mix/0"]')
    entry.get_by_label("entry 1 profile").select_option("wheeled")
    entry.get_by_label("entry 1 available").fill("1")
    second = page.locator('.field[data-pointer="/fleet/mix/1"]')
    second.get_by_label("entry 2 profile").select_option("quadruped")
    second.get_by_label("entry 2 available").fill("3")
    second.get_by_label("entry 2 cost").fill("4")
    page.get_by_label("Objective").select_option("robots")
    shot(page, artifacts, "44-mixed-fleet-form")

    _, plan, doc = plan_and_wait(page, open_service.url)
    assert plan["feasible"], plan["message"]
    composition = {c["profile"]: c["count"] for c in plan["composition"]}
    assert composition["wheeled"] == 1 and composition["quadruped"] >= 1
    robots = plan["robots"]
    assert sorted(r["profile"] for r in robots) == sorted(p for p, n in composition.items() for _ in range(n))
    assert [r["profile"] for r in doc["robots"]] == [r["profile"] for r in robots]
    expect(page.locator("path.robot-path")).to_have_count(len(robots))
    for robot in robots:
        expect(page.locator(f'.robot-legend li[data-robot="{robot["robot_id"]}"]')).to_contain_text(
            f"robot {robot['robot_id']} ({robot['profile']}"
        )
        expect(page.locator(f'table.positions tr[data-robot="{robot["robot_id"]}"]')).to_contain_text(
            robot["profile"]
        )
    summary = page.locator(".summary [data-summary='composition']")
    expect(summary).to_contain_text(f"1 wheeled + {composition['quadruped']} quadruped")
    expect(summary).to_contain_text(f"cost {plan['total_cost']:g}")
    shot(page, artifacts, "45-mixed-fleet-plan")
    no_trouble(page)


def test_the_energy_horizon_chosen_in_the_form(page: Page, open_service: Service, artifacts: Path) -> None:
    new_mission_form(page, open_service.url)
    fill(page, "/name", "recalled at completion")
    horizon = page.get_by_label("Energy horizon")
    # The paper's convention (eq. 8: the fixed draw to the last instant of TRT) is the default.
    expect(horizon).to_have_value("trt")
    expect(horizon.locator("option")).to_have_text(
        ["To TRT (paper)", "To completion (recalled)", "To each robot's last move"]
    )
    horizon.select_option(label="To completion (recalled)")
    expect(horizon).to_have_value("completion")
    shot(page, artifacts, "49-energy-horizon-form")

    with page.expect_request(lambda r: r.method == "POST" and r.url.endswith("/missions")) as posted:
        mission_id, plan, _ = plan_and_wait(page, open_service.url)
    sent = posted.value.post_data_json
    assert sent["energy_horizon"] == "completion" and sent["connectivity"] == 8, sent
    # The stored mission's scenario and its plan say so too.
    assert plan["scenario"]["energy_horizon"] == "completion", plan["scenario"]
    assert plan["energy_horizon"] == "completion"
    assert plan["feasible"], plan["message"]
    expect(page.locator(".summary [data-summary='energy-horizon']")).to_contain_text("Energy to completion")
    shot(page, artifacts, "50-energy-horizon-plan")

    # The form always sends the horizon, the default "trt" too: the JSON mode starts from it.
    new_mission_form(page, open_service.url)
    page.get_by_role("button", name="Paste scenario JSON").click()
    assert json.loads(page.locator("#scenario-json").input_value())["energy_horizon"] == "trt"
    assert mission_id in {m["id"] for m in httpx.get(f"{open_service.url}/missions").json()["items"]}
    no_trouble(page)


def test_a_running_mission_canceled_from_its_page(page: Page, open_service: Service, artifacts: Path) -> None:
    created = httpx.post(f"{open_service.url}/missions", json=slow_scenario())
    assert created.status_code == 202, created.text
    mission_id = created.json()["id"]
    page.goto(f"{open_service.url}/#/missions/{mission_id}")
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", re.compile("queued|running"))
    cancel = page.get_by_role("button", name="Cancel mission")
    expect(cancel).to_be_visible()
    shot(page, artifacts, "46-mission-running")
    cancel.click()
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", "canceled", timeout=WAIT_MS)
    expect(page.get_by_role("button", name="Cancel mission")).to_have_count(0)
    expect(page.locator("#progress")).to_have_count(0)
    assert httpx.get(f"{open_service.url}/missions/{mission_id}").json()["status"] == "canceled"
    shot(page, artifacts, "47-mission-canceled")
    page.get_by_role("link", name="Missions").click()
    row = page.locator(f'tr[data-mission="{mission_id}"]')
    expect(row.locator(".badge")).to_have_attribute("data-status", "canceled")
    no_trouble(page)


def test_an_infeasible_mission_explained(page: Page, open_service: Service, artifacts: Path) -> None:
    new_mission_form(page, open_service.url)
    fill(page, "/name", "too little time")
    fill(page, "/fleet/available", "2")
    fill(page, "/exploration_rate", "99")
    fill(page, "/target_response_time_s", "30")
    page.get_by_role("button", name="Plan this mission").click()
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", "succeeded", timeout=WAIT_MS)
    mission_id = page.url.rsplit("/", 1)[1]
    plan = httpx.get(f"{open_service.url}/missions/{mission_id}/plan").json()
    assert plan["status"] == "infeasible" and not plan["feasible"]
    why = plan["infeasibility"]
    assert why is not None

    expect(page.locator(".summary [data-summary='status']")).to_contain_text("infeasible")
    expect(page.locator(".summary [data-summary='fleet']")).to_contain_text("no fleet of at most 2")
    expect(page.locator(".plan .message")).to_have_text(plan["message"])
    panel = page.get_by_role("region", name="What would meet the target")
    expect(panel).to_be_visible()
    trt = panel.locator("[data-explain='trt']")
    if why["no_trt_suffices"]:
        expect(trt).to_contain_text("No TRT")
    else:
        assert why["shortest_trt_s"] is not None
        expect(trt).to_contain_text(f"{why['shortest_trt_s']:g} s")
        expect(trt).to_contain_text("proven" if why["shortest_trt_proven"] else "found")
        if not why["shortest_trt_proven"]:
            expect(trt).to_contain_text(f"{why['shortest_trt_lower_bound_s']:g} s")
    err = panel.locator("[data-explain='err']")
    expect(err).to_contain_text(f"{100 * why['largest_err']:.1f} %")
    expect(err).to_contain_text("proven" if why["largest_err_proven"] else "at most")
    binding = panel.locator("[data-explain='binding']")
    expect(binding).to_contain_text(why["binding_resource"])
    expect(binding).to_contain_text("proven" if why["binding_resource_proven"] else "not proven")
    expect(binding).to_contain_text(why["binding_reason"])
    # The best-effort plan is still on the map, one path per robot.
    expect(page.locator("path.robot-path")).to_have_count(len(plan["robots"]))
    shot(page, artifacts, "48-infeasible-explained")
    # Keyboard: the tabs stay reachable after the panel.
    page.get_by_role("tab", name="Trials").focus()
    page.keyboard.press("Enter")
    expect(page.locator("table.trials tbody tr")).to_have_count(len(plan["trials"]))
    no_trouble(page)
