"""The ``sarplan`` command line: once as a user would run it (a subprocess), then in-process
(``main(argv)``, the same code without a new interpreter per test)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from app.cli import main
from app.planner import EXPORT_FORMATS, Plan, parse_scenario
from tests.planner.conftest import EXAMPLES


@dataclass(frozen=True)
class Result:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str]) -> Any:
    def in_process(*args: str) -> Result:
        try:
            code = main(list(args))
            message = ""
        except SystemExit as exc:  # as the interpreter would: a message means exit status 1
            code, message = (1, f"{exc.code}\n") if isinstance(exc.code, str) else (exc.code or 0, "")
        out, err = capsys.readouterr()
        return Result(code, out, err + message)

    return in_process


def _subprocess(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_plan_prints_summary_and_writes_files(tmp_path: Path) -> None:
    out, geo = tmp_path / "plan.json", tmp_path / "plan.geojson"
    result = _subprocess(
        "plan", str(EXAMPLES / "georeferenced-obstacles.json"), "--out", str(out), "--geojson", str(geo)
    )
    assert result.returncode == 0, result.stderr
    assert "Status: optimal" in result.stdout
    assert "Fleet size: 2" in result.stdout
    assert "Completion: 8 epochs (80 s), lower bound 8 epochs" in result.stdout
    assert "  1  infeasible_by_bound" in result.stdout
    assert "trying 2 robot(s)..." in result.stderr  # progress while the search runs
    plan = json.loads(out.read_text())
    assert plan["fleet_size"] == 2 and plan["status"] == "optimal"
    assert json.loads(geo.read_text())["type"] == "FeatureCollection"


def test_plan_invalid_scenario_exits_2_naming_fields(run: Any, tmp_path: Path) -> None:
    bad = json.loads((EXAMPLES / "paper-50x50-wheeled.json").read_text())
    bad["exploration_rate"] = 1.5
    bad["fleet"]["profile"] = "hovercraft"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    result = run("plan", str(path))
    assert result.returncode == 2
    assert "exploration_rate: Input should be less than or equal to 1" in result.stderr
    assert result.stdout == ""


def test_plan_unknown_profile_exits_2(run: Any, tmp_path: Path) -> None:
    bad = json.loads((EXAMPLES / "paper-50x50-wheeled.json").read_text())
    bad["fleet"]["profile"] = "hovercraft"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    result = run("plan", str(path))
    assert result.returncode == 2
    assert "fleet.profile: unknown energy profile 'hovercraft'" in result.stderr


def test_plan_above_a_size_limit_exits_2_naming_the_limit(run: Any, tmp_path: Path) -> None:
    huge = json.loads((EXAMPLES / "paper-50x50-wheeled.json").read_text())
    huge.update(area={"width_m": 500_000, "height_m": 1}, cell_size_m=1, start=None)
    path = tmp_path / "huge.json"
    path.write_text(json.dumps(huge))
    result = run("plan", str(path))
    assert result.returncode == 2
    assert (
        "cell_size_m: the area spans 500000 x 1 = 500000 cells of 1 m (use larger cells); this "
        "service's limit is 250000 (max_grid_cells)"
    ) in result.stderr
    assert result.stdout == ""


def test_plan_refuses_json_infinity(run: Any, tmp_path: Path) -> None:
    path = tmp_path / "inf.json"
    text = (EXAMPLES / "paper-50x50-wheeled.json").read_text()
    path.write_text(text.replace('"target_response_time_s": 90', '"target_response_time_s": Infinity'))
    assert "Infinity" in path.read_text()
    result = run("plan", str(path))
    assert result.returncode == 2
    assert "target_response_time_s: Input should be a finite number" in result.stderr


def test_plan_missing_file_and_bad_json(run: Any, tmp_path: Path) -> None:
    result = run("plan", str(tmp_path / "nope.json"))
    assert result.returncode == 1 and "no such file" in result.stderr
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    result = run("plan", str(broken))
    assert result.returncode == 1 and "not valid JSON" in result.stderr


def test_plan_infeasible_exits_3(run: Any, tmp_path: Path) -> None:
    data = json.loads((EXAMPLES / "paper-50x50-wheeled.json").read_text())
    data["fleet"]["available"] = 2
    path = tmp_path / "two.json"
    path.write_text(json.dumps(data))
    result = run("plan", str(path))
    assert result.returncode == 3
    assert "Status: infeasible" in result.stdout
    assert "No fleet of at most 2 robots explores 18 of 25 cells within 90 s." in result.stdout
    # Two robots explore at most 1 + 2 x 8 = 17 cells; the planner proves 17 is reached.
    assert "All 2 robots can explore 17 cells (68.0%)." in result.stdout


def test_geojson_without_georeference_exits_1(run: Any, tmp_path: Path) -> None:
    result = run("plan", str(EXAMPLES / "paper-50x50-wheeled.json"), "--geojson", str(tmp_path / "g.json"))
    assert result.returncode == 1
    assert "GeoJSON needs a georeferenced scenario" in result.stderr


def test_profiles_lists_builtins(run: Any) -> None:
    result = run("profiles")
    assert result.returncode == 0
    assert result.stdout.splitlines()[1].split()[:2] == ["wheeled", "4"]
    as_json = json.loads(run("profiles", "--json").stdout)
    assert [p["name"] for p in as_json] == ["wheeled", "quadruped"]


EXPECTED_FLEET = json.loads((EXAMPLES / "paper-expected.json").read_text())


@pytest.mark.parametrize("name", sorted(EXPECTED_FLEET))
def test_plan_paper_scenarios_give_the_papers_fleet_sizes(run: Any, name: str) -> None:
    result = run("plan", str(EXAMPLES / f"{name}.json"))
    assert result.returncode == 0, result.stderr
    assert f"Fleet size: {EXPECTED_FLEET[name]['fleet_size']}\n" in result.stdout
    assert "Status: optimal" in result.stdout


def test_a_time_budget_already_spent_exits_3_with_the_trials_so_far(run: Any) -> None:
    # 3 robots are needed; R = 1 and 2 fall to counting bounds, then the budget is spent.
    result = run("plan", str(EXAMPLES / "paper-50x50-wheeled.json"), "--time-budget-s", "1e-9")
    assert result.returncode == 3
    assert "sarplan: Planning time limit reached:" in result.stderr
    assert "  R=2: infeasible_by_bound" in result.stderr


def _corridor(tmp_path: Path) -> Path:
    """A 6 x 1 corridor, 6 instants, everything to explore from its west end: one wheeled robot
    does it in 5 moves (3 available)."""
    doc = {
        "name": "corridor",
        "area": {"width_m": 60, "height_m": 10},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "exploration_rate": 1.0,
        "target_response_time_s": 60,
        "fleet": {"profile": "wheeled", "available": 3},
    }
    path = tmp_path / "corridor.json"
    path.write_text(json.dumps(doc))
    return path


def test_replan_from_a_plan_and_a_field_report(run: Any, tmp_path: Path) -> None:
    parent_path = tmp_path / "plan.json"
    assert run("plan", str(_corridor(tmp_path)), "--out", str(parent_path)).returncode == 0
    parent = json.loads(parent_path.read_text())
    assert parent["scenario"]["name"] == "corridor" and parent["fleet_size"] == 1
    robot = parent["robots"][0]
    at_2 = robot["path"][2]
    # Robot 1 is lost at 20 s; the cells it explored count; one robot is sent from the start.
    state = {
        "elapsed_s": 20,
        "robots": [{"robot_id": 1, "status": "lost"}],
        "explored_cells": "as_planned",
        "reinforcements": True,
    }
    state_path, out = tmp_path / "state.json", tmp_path / "replan.json"
    state_path.write_text(json.dumps(state))
    result = run("replan", str(parent_path), str(state_path), "--out", str(out))
    assert result.returncode == 3, result.stderr  # one robot from the start cannot make it in time
    assert "The 0 robot(s) that continue and at most 2 more cannot explore 6 of 6 cells" in result.stdout
    assert "All 2 robots can explore" in result.stdout
    replan = json.loads(out.read_text())
    assert replan["replan"]["lost"] == [1] and replan["replan"]["explored_before"] == 3
    assert [r["robot_id"] for r in replan["robots"]] == [2, 3]  # the rest of the fleet, new ids
    # The same robot active where the plan had it: it continues, nothing is added.
    state["robots"] = [
        {
            "robot_id": 1,
            "status": "active",
            "x_m": at_2["x_m"],
            "y_m": at_2["y_m"],
            "battery_j": robot["battery_j"][2],
        }
    ]
    state_path.write_text(json.dumps(state))
    result = run("replan", str(parent_path), str(state_path), "--out", str(out))
    assert result.returncode == 0, result.stderr
    replan = json.loads(out.read_text())
    assert replan["replan"]["continuing"] == [1] and replan["replan"]["added"] == []
    assert replan["completion_s"] == parent["completion_s"]
    assert replan["robots"][0]["path"][0]["time_s"] == 20
    # A replan of the replan: the report is checked against it (robot 7 is in no plan).
    state["robots"] = [{"robot_id": 7, "status": "lost"}]
    state_path.write_text(json.dumps(state))
    result = run("replan", str(out), str(state_path))
    assert result.returncode == 2
    assert "robots.0.robot_id: no robot 7 in the plan (robots 1)" in result.stderr
    assert "robots: robot 1 of the plan is not reported" in result.stderr


FIGURE_FILES = ["battery.png", "battery.svg", "explored.png", "explored.svg"]


def test_plot_writes_the_four_figures_of_a_plan_and_of_a_replan(run: Any, tmp_path: Path) -> None:
    parent_path, figures = tmp_path / "plan.json", tmp_path / "figures" / "plan"
    result = run("plan", str(_corridor(tmp_path)), "--out", str(parent_path), "--plot", str(figures))
    assert result.returncode == 0, result.stderr
    assert f"Figures written to {figures}\n" in result.stdout
    assert sorted(p.name for p in figures.iterdir()) == FIGURE_FILES
    assert (figures / "explored.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert b"corridor: explored area" in (figures / "explored.svg").read_bytes()

    state = tmp_path / "state.json"
    state.write_text(json.dumps({"elapsed_s": 20, "robots": [{"robot_id": 1, "status": "lost"}]}))
    again = tmp_path / "figures" / "replan"
    result = run("replan", str(parent_path), str(state), "--plot", str(again))
    assert result.returncode == 3, result.stderr  # infeasible: its best effort is drawn all the same
    assert f"Figures written to {again}\n" in result.stdout
    assert sorted(p.name for p in again.iterdir()) == FIGURE_FILES
    assert b"replan from 20 s, lost robot 1" in (again / "battery.svg").read_bytes()


def test_plot_into_a_file_exits_1(run: Any, tmp_path: Path) -> None:
    taken = tmp_path / "taken"
    taken.write_text("")
    result = run("plan", str(_corridor(tmp_path)), "--plot", str(taken))
    assert result.returncode == 1
    assert f"sarplan: {taken}: cannot write the figures (File exists)" in result.stderr


def test_export_writes_each_format_from_the_plan_file(run: Any, tmp_path: Path) -> None:
    data = json.loads((EXAMPLES / "georeferenced-obstacles.json").read_text())
    data["start_time"] = "2026-05-01T08:00:00Z"
    scenario_path, plan_path = tmp_path / "scenario.json", tmp_path / "plan.json"
    scenario_path.write_text(json.dumps(data))
    assert run("plan", str(scenario_path), "--out", str(plan_path)).returncode == 0
    plan = Plan.model_validate_json(plan_path.read_text())
    scenario = parse_scenario(plan.scenario)
    for name, fmt in EXPORT_FORMATS.items():
        out = tmp_path / f"plan.{fmt.extension}"
        result = run("export", str(plan_path), "--format", name, "--out", str(out))
        assert result.returncode == 0, result.stderr
        assert result.stdout == f"{fmt.title} written to {out}\n"
        assert out.read_bytes().decode() == fmt.render(plan, scenario)  # CSV's CRLF kept
    # Without --out, the export is the standard output and nothing else.
    result = run("export", str(plan_path), "--format", "csv")
    assert result.returncode == 0
    assert result.stdout == (tmp_path / "plan.csv").read_bytes().decode()
    assert result.stdout.splitlines()[1].split(",")[3] == "2026-05-01T08:00:00Z"


def test_export_of_a_plan_without_its_scenario_exits_2(run: Any, tmp_path: Path) -> None:
    plan_path = tmp_path / "plan.json"
    assert run("plan", str(_corridor(tmp_path)), "--out", str(plan_path)).returncode == 0
    old = json.loads(plan_path.read_text())
    del old["scenario"]  # as plans were stored before they carried it
    plan_path.write_text(json.dumps(old))
    result = run("export", str(plan_path), "--format", "csv")
    assert result.returncode == 2
    assert (
        f"sarplan: {plan_path} does not carry its scenario (plan it again with this version)" in result.stderr
    )
    assert result.stdout == ""


def test_export_in_lon_lat_of_a_scenario_without_georeference_exits_1(run: Any, tmp_path: Path) -> None:
    plan_path = tmp_path / "plan.json"
    assert run("plan", str(_corridor(tmp_path)), "--out", str(plan_path)).returncode == 0
    result = run("export", str(plan_path), "--format", "kml")
    assert result.returncode == 1
    assert "sarplan: Scenario is not georeferenced: KML needs a georeferenced scenario" in result.stderr
    assert run("export", str(plan_path), "--format", "waypoints.yaml").returncode == 0  # local frame
