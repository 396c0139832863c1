"""The dashboard in a real browser (Debian's Chromium, headless, driven by Playwright) against
a real ``sarplan serve``: create a mission through the form, watch it succeed, read its plan on
the map (one path per robot, the slider moves the robots), open the charts, the trials and a
download; a validation error beside its field; a study pasted as JSON, watched until it
finishes, its table, curves and figures, and a study canceled; the key prompt and a viewer
without create or cancel buttons; the desktop (1280 x 800) and tablet (820 x 1180) layouts.
Every step is a screenshot in the ``artifacts`` folder (printed at the start of the run).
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
from tests.web.conftest import TABLET, WAIT_MS, Service

pytestmark = pytest.mark.browser


def shot(page: Page, artifacts: Path, name: str) -> None:
    page.screenshot(path=str(artifacts / f"{name}.png"), full_page=True)


def no_trouble(page: Page) -> None:
    console = page.console  # type: ignore[attr-defined]
    assert console.violations() == [], console.violations()
    assert console.errors == [], console.errors


def fill(page: Page, pointer: str, value: str) -> None:
    page.locator(f'.field[data-pointer="{pointer}"] input').fill(value)


def click_map(page: Page, selector: str, fx: float, fy: float) -> None:
    box = page.locator(selector).bounding_box()
    assert box is not None
    page.mouse.click(box["x"] + fx * box["width"], box["y"] + fy * box["height"])


def robot_positions(page: Page) -> list[str]:
    return page.locator("table.positions td.position").all_inner_texts()


def marker_boxes(page: Page) -> list[tuple[float, float]]:
    boxes = []
    for marker in page.locator(".robot-icon").all():
        box = marker.bounding_box()
        assert box is not None
        boxes.append((round(box["x"], 1), round(box["y"], 1)))
    return boxes


def new_mission_form(page: Page, url: str) -> None:
    page.goto(f"{url}/#/missions/new")
    expect(page.get_by_role("heading", name="New mission")).to_be_visible()


def test_a_mission_from_the_form_to_its_plan(page: Page, open_service: Service, artifacts: Path) -> None:
    page.goto(open_service.url + "/")
    expect(page.get_by_role("heading", name="Missions")).to_be_visible()
    expect(page.get_by_text("open mode (no key)")).to_be_visible()
    shot(page, artifacts, "01-missions-empty")

    page.get_by_role("link", name="New mission").first.click()
    expect(page.get_by_role("heading", name="New mission")).to_be_visible()
    # Draw the area, then an obstacle, on the map; then set exact numbers in the form.
    page.locator('[data-tool="area-rect"]').click()
    click_map(page, "#draw-map", 0.2, 0.8)
    click_map(page, "#draw-map", 0.7, 0.2)
    drawn_width = float(page.locator('.field[data-pointer="/area/width_m"] input').input_value())
    assert drawn_width > 0 and drawn_width != 50
    fill(page, "/area/width_m", "50")
    fill(page, "/area/height_m", "50")
    page.locator('[data-tool="obstacle"]').click()
    click_map(page, "#draw-map", 0.45, 0.45)
    click_map(page, "#draw-map", 0.55, 0.55)
    obstacle = page.locator('.field[data-pointer="/obstacles/0"] input')
    expect(obstacle).to_have_count(4)
    for k, v in enumerate(("20", "20", "10", "10")):
        obstacle.nth(k).fill(v)
    expect(page.locator("path.draw-obstacle")).to_have_count(1)
    fill(page, "/name", "browser test")
    shot(page, artifacts, "02-new-mission-drawn")

    page.get_by_role("button", name="Plan this mission").click()
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", "succeeded", timeout=WAIT_MS)
    mission_id = page.url.rsplit("/", 1)[1]
    plan: dict[str, Any] = httpx.get(f"{open_service.url}/missions/{mission_id}/plan").json()
    assert plan["scenario"]["obstacles"] == [{"x_m": 20.0, "y_m": 20.0, "width_m": 10.0, "height_m": 10.0}]
    assert plan["scenario"]["area"] == {"width_m": 50.0, "height_m": 50.0}
    robots = plan["robots"]
    assert len(robots) == plan["fleet_size"] >= 2

    # One path per robot, each robot's own, and a marker per robot.
    paths = page.locator("path.robot-path")
    expect(paths).to_have_count(len(robots))
    for robot in robots:
        expect(page.locator(f"path.robot-path-{robot['robot_id']}")).to_have_count(1)
    expect(page.locator(".robot-icon")).to_have_count(len(robots))
    expect(page.locator("path.obstacle")).to_have_count(1)
    shot(page, artifacts, "03-plan-map-last-instant")

    # The slider moves the robots: at t_1 every robot is at the start, at t_N where its path ends.
    slider = page.locator("#instant")
    slider.fill("1")
    expect(page.locator("#instant-readout")).to_contain_text("0 s")
    first = robot_positions(page)
    assert first == ["5, 5"] * len(robots)
    at_start = marker_boxes(page)
    shot(page, artifacts, "04-plan-map-first-instant")
    last_instant = plan["grid"]["instants"]
    slider.fill(str(last_instant))
    last = robot_positions(page)
    expected = [f"{r['path'][-1]['x_m']:g}, {r['path'][-1]['y_m']:g}" for r in robots]
    assert last == expected
    assert marker_boxes(page) != at_start
    # From the keyboard: the slider takes arrow keys.
    slider.focus()
    page.keyboard.press("Home")
    expect(page.locator("#instant-readout")).to_contain_text("t1")
    page.keyboard.press("ArrowRight")
    expect(page.locator("#instant-readout")).to_contain_text("t2")
    page.get_by_role("button", name="Play").click()
    expect(page.locator("#instant-readout")).to_contain_text(f"t{last_instant}", timeout=WAIT_MS)
    expect(page.get_by_role("button", name="Play")).to_be_visible()

    page.get_by_role("tab", name="Charts").click()
    expect(page.locator("#chart-explored canvas")).to_have_count(1)
    expect(page.locator("#chart-battery canvas")).to_have_count(1)
    expect(page.locator("#chart-explored .u-legend")).to_contain_text("ERR 70%")
    for robot in robots:
        expect(page.locator("#chart-battery .u-legend")).to_contain_text(f"robot {robot['robot_id']}")
    shot(page, artifacts, "05-plan-charts")

    page.get_by_role("tab", name="Trials").click()
    expect(page.locator("table.trials tbody tr")).to_have_count(len(plan["trials"]))
    shot(page, artifacts, "06-plan-trials")

    page.get_by_role("tab", name="Downloads").click()
    with page.expect_download() as download:
        page.locator('[data-download="plan"]').click()
    saved = artifacts / "downloaded-plan.json"
    download.value.save_as(saved)
    assert json.loads(saved.read_text())["fleet_size"] == plan["fleet_size"]
    shot(page, artifacts, "07-plan-downloads")

    # Replan from the field: robot 2 is lost half-way; the replan is a mission of its own.
    page.get_by_role("tab", name="Replan").click()
    page.get_by_label("Elapsed since deployment [s]").fill("40")
    page.get_by_role("button", name="Fill positions from the plan at that time").click()
    page.get_by_label("Robot 2 status").select_option("lost")
    shot(page, artifacts, "08-replan-form")
    page.get_by_role("button", name="Replan", exact=True).click()
    expect(page.locator(".meta")).to_contain_text("replan of")
    replan_id = page.url.rsplit("/", 1)[1]
    assert replan_id != mission_id
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", re.compile("succeeded|failed"))
    replan = httpx.get(f"{open_service.url}/missions/{replan_id}").json()
    assert replan["parent_id"] == mission_id

    page.get_by_role("link", name="Missions").click()
    row = page.locator(f'tr[data-mission="{mission_id}"]')
    expect(row.locator(".badge")).to_have_attribute("data-status", "succeeded")
    expect(row).to_contain_text(f"{plan['fleet_size']} robot(s)")
    shot(page, artifacts, "08-missions-list-with-replan")
    no_trouble(page)


def test_an_invalid_field_is_shown_beside_it(page: Page, open_service: Service, artifacts: Path) -> None:
    new_mission_form(page, open_service.url)
    fill(page, "/name", "invalid")
    fill(page, "/cell_size_m", "-5")
    fill(page, "/exploration_rate", "150")
    page.get_by_role("button", name="Plan this mission").click()
    expect(page.locator('.field[data-pointer="/cell_size_m"] .field-error')).to_contain_text("greater than 0")
    expect(page.locator('.field[data-pointer="/exploration_rate"] .field-error')).to_be_visible()
    expect(page.locator('.field[data-pointer="/cell_size_m"] input')).to_have_attribute(
        "aria-invalid", "true"
    )
    shot(page, artifacts, "09-validation-errors-beside-fields")

    # Once the form is well-formed the planner checks the rest: 3 m/s is above the wheeled
    # profile's maximum speed (2 m/s).
    fill(page, "/cell_size_m", "10")
    fill(page, "/exploration_rate", "70")
    fill(page, "/speed_mps", "3")
    page.get_by_role("button", name="Plan this mission").click()
    expect(page.locator('.field[data-pointer="/speed_mps"] .field-error')).to_contain_text("maximum speed")
    expect(page.locator('.field[data-pointer="/cell_size_m"] .field-error')).to_have_count(0)
    shot(page, artifacts, "10-validation-error-speed")

    # The same scenario pasted as JSON: the errors are listed with their pointers.
    page.get_by_role("button", name="Paste scenario JSON").click()
    scenario = json.loads(page.locator("#scenario-json").input_value())
    assert scenario["speed_mps"] == 3
    scenario["exploration_rate"] = 1.5
    page.locator("#scenario-json").fill(json.dumps(scenario))
    page.get_by_role("button", name="Plan this mission").click()
    expect(page.locator(".problem")).to_contain_text("/exploration_rate")
    shot(page, artifacts, "11-validation-error-json")
    names = [m["name"] for m in httpx.get(f"{open_service.url}/missions").json()["items"]]
    assert "invalid" not in names
    no_trouble(page)


def test_profiles_can_be_created_and_edited(page: Page, open_service: Service, artifacts: Path) -> None:
    page.goto(open_service.url + "/#/profiles")
    expect(page.locator('tr[data-profile="wheeled"]')).to_contain_text("built in")
    page.get_by_role("button", name="New profile").click()
    values = {
        "/name": "scout",
        "/rx_w": "1",
        "/tx_w": "1",
        "/sensing_w": "3",
        "/idle_w": "1",
        "/battery_j": "4000",
    }
    for pointer, value in values.items():
        fill(page, pointer, value)
    fill(page, "/max_speed_mps", "")
    page.get_by_role("button", name="Create profile").click()
    expect(page.locator('.field[data-pointer="/max_speed_mps"] .field-error')).to_be_visible()
    shot(page, artifacts, "12-profile-error")
    fill(page, "/max_speed_mps", "2")
    page.get_by_role("button", name="Create profile").click()
    row = page.locator('tr[data-profile="scout"]')
    expect(row).to_contain_text("4.0 kJ")
    row.get_by_role("button", name="Edit").click()
    fill(page, "/battery_j", "8000")
    page.get_by_role("button", name="Save").click()
    expect(row).to_contain_text("8.0 kJ")
    shot(page, artifacts, "13-profiles")
    assert httpx.get(f"{open_service.url}/profiles/scout").json()["battery_j"] == 8000
    no_trouble(page)


def tiny_study(**changes: Any) -> dict[str, Any]:
    """3 x 3 cells of 10 m, 10 s epochs, TRT 40 s: N = 4 instants, every robot starting in the
    corner cell. R robots explore at most 1 + 3R cells by t_4 (each adds at most one a epoch) and
    every cell is within two moves of the corner, so ERR 0.3, 0.5 and 0.9 (K = 3, 5 and 9 of the
    9 cells) take 1, 2 and 3 robots (as tests/api/test_studies.py's tiny study, ERR 0.3 added).
    Curves for 1 and 2 robots: 1, 2, 3, 4 and 1, 3, 5, 7 cells, meeting the bound."""
    study: dict[str, Any] = {
        "name": "browser study",
        "scenario": {
            "name": "30 m block",
            "area": {"width_m": 30, "height_m": 30},
            "cell_size_m": 10,
            "speed_mps": 1.0,
            "epoch_s": 10,
            "start": {"x_m": 5, "y_m": 5},
            "exploration_rate": 0.5,
            "target_response_time_s": 40,
            "fleet": {"profile": "wheeled", "available": 3},
            "solver": {"coverage_time_limit_s": 600},
        },
        "vary": {"exploration_rate": [0.3, 0.5, 0.9]},
        "curves": {"fleet_sizes": [1, 2]},
    }
    study.update(changes)
    return study


def slow_study(points: int = 2) -> dict[str, Any]:
    """Points that each search for seconds (``slow_scenario``'s maze), so a cancel lands first."""
    return {
        "name": "slow study",
        "scenario": slow_scenario(),
        "vary": {"exploration_rate": [0.95, 0.96][:points]},
    }


def paste_study(page: Page, study: dict[str, Any]) -> None:
    page.locator("#study-json").fill(json.dumps(study, indent=2))
    page.get_by_role("button", name="Start this study").click()


def test_a_study_from_the_page_to_its_figures(page: Page, open_service: Service, artifacts: Path) -> None:
    page.goto(open_service.url + "/#/studies")
    expect(page.get_by_role("heading", name="Studies")).to_be_visible()
    expect(page.get_by_text("No studies yet.")).to_be_visible()
    shot(page, artifacts, "20-studies-empty")
    page.get_by_role("link", name="New study").click()
    expect(page.get_by_role("heading", name="New study")).to_be_visible()
    example = json.loads(page.locator("#study-json").input_value())
    assert set(example) == {"name", "scenario", "vary", "curves"}
    shot(page, artifacts, "21-new-study-example")

    # The service's errors point into the request; they are listed beside the box with them.
    paste_study(page, tiny_study(vary={"exploration_rate": [0.5, 1.5]}))
    problem = page.locator("#study-problems .problem")
    expect(problem).to_contain_text("/vary/exploration_rate/1")
    expect(problem).to_contain_text("less than or equal to 1")
    expect(page.locator("#study-json")).to_have_attribute("aria-invalid", "true")
    shot(page, artifacts, "22-new-study-validation-error")
    paste_study(page, tiny_study(curves={"fleet_sizes": [1, 1]}))
    expect(problem).to_contain_text("/curves")
    page.locator("#study-json").fill("{not json")
    page.get_by_role("button", name="Start this study").click()
    expect(problem).to_contain_text("not valid JSON")
    assert httpx.get(f"{open_service.url}/studies").json()["items"] == []

    paste_study(page, tiny_study())
    expect(page.get_by_role("heading", name="browser study")).to_be_visible()
    study_id = page.url.rsplit("/", 1)[1]
    shot(page, artifacts, "23-study-submitted")
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", "succeeded", timeout=WAIT_MS)
    expect(page.locator("#study-progress")).to_contain_text("3 / 3")
    # The table: the varied key by its name, the fleet sizes known by reasoning (tiny_study).
    expect(page.locator("table.points thead")).to_contain_text("exploration_rate")
    rows = page.locator("table.points tbody tr")
    expect(rows).to_have_count(3)
    expect(rows.locator('td[data-parameter="exploration_rate"]')).to_have_text(["0.3", "0.5", "0.9"])
    expect(rows.locator("td.fleet-size")).to_have_text(["1", "2", "3"])
    expect(rows.locator("td.proven")).to_have_text(["✔ proven"] * 3)
    expect(rows.locator(".badge")).to_have_text(["✔ succeeded"] * 3)
    document = httpx.get(f"{open_service.url}/studies/{study_id}").json()
    assert [row["fleet_size"] for row in document["table"]] == [1, 2, 3]

    # A chart per point, one curve per fleet size of the curves (all proven: no bound drawn),
    # and ERR.
    charts = page.locator(".study-curves .chart")
    expect(charts).to_have_count(3)
    expect(page.locator(".study-curves .chart canvas")).to_have_count(3)
    for index, err in enumerate((30, 50, 90)):
        chart = page.locator(f"#chart-point-{index}")
        expect(chart).to_have_attribute("data-fleet-sizes", "1,2")
        expect(chart.locator(".u-legend .u-label")).to_have_text(
            ["epoch", "1 robot", "2 robots", f"ERR {err}%"]
        )
    # The server's figures, fetched once every point has finished.
    figures = page.locator(".study-figure")
    expect(figures).to_have_count(2)
    assert [f.get_attribute("data-figure") for f in figures.all()] == [
        "fleet_size-exploration_rate",
        "curves",
    ]
    images = page.locator(".study-figure img")
    expect(images).to_have_count(2)
    for image in images.all():
        expect(image).to_have_attribute("src", re.compile("^blob:"))
        page.wait_for_function("img => img.complete && img.naturalWidth > 0", arg=image.element_handle())
    shot(page, artifacts, "24-study-finished")
    page.locator(".study-curves").scroll_into_view_if_needed()
    page.screenshot(path=str(artifacts / "25-study-charts-viewport.png"))
    page.locator(".study-figures").scroll_into_view_if_needed()
    page.screenshot(path=str(artifacts / "26-study-figures-viewport.png"))
    with page.expect_download() as download:
        page.get_by_role("button", name="PNG of curves").click()
    assert download.value.suggested_filename == "curves.png"

    # Each point links to its mission's page, which links back.
    rows.nth(1).get_by_role("link", name="mission of point 1").click()
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", "succeeded")
    expect(page.locator(".meta")).to_contain_text("point 1 of")
    expect(page.locator("path.robot-path")).to_have_count(2)
    shot(page, artifacts, "27-study-point-mission")
    page.get_by_role("link", name="its study").click()
    expect(page.get_by_role("heading", name="browser study")).to_be_visible()

    page.get_by_role("link", name="Studies", exact=True).click()
    row = page.locator(f'tr[data-study="{study_id}"]')
    expect(row.locator(".badge")).to_have_attribute("data-status", "succeeded")
    expect(row).to_contain_text("3 / 3")
    shot(page, artifacts, "28-studies-list")

    for name, viewport in (("desktop", {"width": 1280, "height": 800}), ("tablet", TABLET)):
        page.set_viewport_size(viewport)
        page.goto(f"{open_service.url}/#/studies/{study_id}")
        expect(page.locator(".study-figure img")).to_have_count(2)
        expect(page.locator(".study-curves .chart canvas")).to_have_count(3)
        _no_horizontal_scroll(page)
        shot(page, artifacts, f"29-{name}-study")
        page.goto(f"{open_service.url}/#/studies/new")
        expect(page.locator("#study-json")).to_be_visible()
        _no_horizontal_scroll(page)
    no_trouble(page)


def test_a_study_canceled_from_its_page(page: Page, open_service: Service, artifacts: Path) -> None:
    created = httpx.post(f"{open_service.url}/studies", json=slow_study())
    assert created.status_code == 202, created.text
    study_id = created.json()["id"]
    page.goto(f"{open_service.url}/#/studies/{study_id}")
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", re.compile("queued|running"))
    expect(page.locator(".study-figures")).to_contain_text("Drawn once every point has finished")
    shot(page, artifacts, "30-study-running")
    page.get_by_role("button", name="Cancel study").click()
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", "canceled", timeout=WAIT_MS)
    expect(page.get_by_role("button", name="Cancel study")).to_have_count(0)
    expect(page.locator("table.points .badge").first).to_have_attribute(
        "data-status", re.compile("canceled|succeeded")
    )
    # A canceled study's figures draw what was planned (here: nothing) and say so.
    expect(page.locator(".study-figure img")).to_have_count(1)
    page.wait_for_function(
        "img => img.complete && img.naturalWidth > 0", arg=page.locator(".study-figure img").element_handle()
    )
    shot(page, artifacts, "31-study-canceled")
    page.get_by_role("link", name="Studies", exact=True).click()
    expect(page.locator(f'tr[data-study="{study_id}"] .badge')).to_have_attribute("data-status", "canceled")
    no_trouble(page)


def test_the_key_prompt_and_a_viewer_without_create_buttons(
    page: Page, keyed_service: Service, artifacts: Path
) -> None:
    operator = keyed_service.operator_key  # type: ignore[attr-defined]
    viewer = keyed_service.create_key("rescue", "viewer")
    scenario = json.loads((Path(__file__).parents[2] / "examples" / "paper-50x50-wheeled.json").read_text())
    created = httpx.post(
        f"{keyed_service.url}/missions", json=scenario, headers={"Authorization": f"Bearer {operator}"}
    )
    assert created.status_code == 202, created.text

    page.goto(keyed_service.url + "/")
    expect(page.get_by_label("API key")).to_be_visible()
    shot(page, artifacts, "14-key-prompt")
    page.get_by_label("API key").fill("sarplan_" + "x" * 43)
    page.get_by_role("button", name="Use this key").click()
    expect(page.locator(".key-prompt .field-error")).to_be_visible()
    page.get_by_label("API key").fill(viewer)
    page.get_by_role("button", name="Use this key").click()
    expect(page.get_by_text("rescue · viewer")).to_be_visible()
    row = page.locator(f'tr[data-mission="{created.json()["id"]}"]')
    expect(row.locator(".badge")).to_have_attribute("data-status", "succeeded", timeout=WAIT_MS)
    expect(page.get_by_role("link", name="New mission")).to_have_count(0)
    expect(page.get_by_role("button", name="Cancel")).to_have_count(0)
    assert page.evaluate("sessionStorage.getItem('sarplan.key')") == viewer
    shot(page, artifacts, "15-viewer-missions")
    row.get_by_role("link").first.click()
    expect(page.locator("path.robot-path")).to_have_count(3)
    expect(page.get_by_role("tab", name="Replan")).to_have_count(0)
    expect(page.get_by_role("button", name="Cancel mission")).to_have_count(0)
    page.get_by_role("link", name="Profiles").click()
    expect(page.locator('tr[data-profile="wheeled"]')).to_be_visible()
    expect(page.get_by_role("button", name="New profile")).to_have_count(0)
    expect(page.get_by_role("button", name="Edit")).to_have_count(0)
    shot(page, artifacts, "16-viewer-profiles")

    # A study still planning: the viewer sees it, but neither New study nor a cancel button.
    study = httpx.post(
        f"{keyed_service.url}/studies", json=slow_study(), headers={"Authorization": f"Bearer {operator}"}
    )
    assert study.status_code == 202, study.text
    study_id = study.json()["id"]
    page.get_by_role("link", name="Studies", exact=True).click()
    row = page.locator(f'tr[data-study="{study_id}"]')
    expect(row.locator(".badge")).to_have_attribute("data-status", re.compile("queued|running"))
    expect(page.get_by_role("link", name="New study")).to_have_count(0)
    expect(page.get_by_role("button", name="Cancel")).to_have_count(0)
    row.get_by_role("link").first.click()
    expect(page.get_by_role("heading", name="slow study")).to_be_visible()
    expect(page.locator(".page-head .badge")).to_have_attribute("data-status", re.compile("queued|running"))
    expect(page.get_by_role("button", name="Cancel study")).to_have_count(0)
    shot(page, artifacts, "16-viewer-study")
    canceled = httpx.post(
        f"{keyed_service.url}/studies/{study_id}/cancel", headers={"Authorization": f"Bearer {operator}"}
    )
    assert canceled.status_code == 202, canceled.text
    no_trouble(page)


def _no_horizontal_scroll(page: Page) -> None:
    width = page.evaluate("[document.documentElement.scrollWidth, document.documentElement.clientWidth]")
    assert width[0] <= width[1], width


def test_desktop_and_tablet_layouts(page: Page, open_service: Service, artifacts: Path) -> None:
    scenario = json.loads((Path(__file__).parents[2] / "examples" / "paper-50x50-wheeled.json").read_text())
    scenario["area"]["origin"] = {"lon": 11.3426, "lat": 44.4949}
    created = httpx.post(f"{open_service.url}/missions", json=scenario)
    assert created.status_code == 202, created.text
    mission = created.json()["id"]
    for name, viewport in (("desktop", {"width": 1280, "height": 800}), ("tablet", TABLET)):
        page.set_viewport_size(viewport)
        page.goto(f"{open_service.url}/#/missions/{mission}")
        expect(page.locator(".page-head .badge")).to_have_attribute(
            "data-status", "succeeded", timeout=WAIT_MS
        )
        expect(page.locator("path.robot-path")).to_have_count(3)
        expect(page.locator("#plan-map")).to_be_in_viewport()
        _no_horizontal_scroll(page)
        shot(page, artifacts, f"17-{name}-plan")
        page.goto(f"{open_service.url}/#/missions/new")
        expect(page.locator("#draw-map")).to_be_visible()
        _no_horizontal_scroll(page)
        shot(page, artifacts, f"18-{name}-new-mission")
        page.goto(f"{open_service.url}/#/missions")
        expect(page.locator("table.missions")).to_be_visible()
        _no_horizontal_scroll(page)
        shot(page, artifacts, f"19-{name}-missions")
    # Keyboard: the first Tab reaches the skip link, the next ones the main navigation, with a
    # visible focus ring.
    page.keyboard.press("Tab")
    expect(page.locator(":focus")).to_have_text("Skip to content")
    page.keyboard.press("Tab")
    expect(page.locator(":focus")).to_have_text("Missions")
    outline = page.evaluate("getComputedStyle(document.activeElement).outlineStyle")
    assert outline == "solid"
    # A georeferenced plan downloads in the lon/lat formats too (three of them here).
    page.goto(f"{open_service.url}/#/missions/{mission}")
    page.get_by_role("tab", name="Downloads").click()
    for path in ("plan.geojson", "plan.kml", "plan.csv"):
        with page.expect_download() as download:
            page.locator(f'[data-download="{path}"]').click()
        assert download.value.suggested_filename == f"{mission}.{path.removeprefix('plan.')}"
    no_trouble(page)
