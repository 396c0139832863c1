"""The figures of a plan (``app.planner.output.figures``): the plotted data is the plan's, the
target lines sit at ERR and TRT, and SVG and PNG are well-formed and the same on every render."""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from app.planner import Plan, parse_replan, parse_scenario, plan_mission, replan_mission
from app.planner.output.figure_style import PNG_DPI, SIZE_IN
from app.planner.output.figures import (
    FIGURE_FORMATS,
    FIGURE_NAMES,
    MANY_ROBOTS,
    battery_figure,
    explored_figure,
    render_figure,
)
from tests.planner.conftest import load_example

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SVG = "{http://www.w3.org/2000/svg}"


@pytest.fixture(scope="module")
def paper_plan() -> Plan:
    """The paper's 50 x 50 m wheeled scenario: 3 robots, completion 60 s, ERR 70%, TRT 90 s."""
    return plan_mission(parse_scenario(load_example("paper-50x50-wheeled")))


def _corridor() -> dict[str, Any]:
    """A 6 x 1 corridor of 10 m cells explored from its west end by one wheeled robot."""
    return {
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


def _line(figure: Figure, gid: str) -> Line2D:
    (line,) = [line for line in figure.axes[0].get_lines() if line.get_gid() == gid]
    return line


def _xy(line: Line2D) -> tuple[list[float], list[float]]:
    return np.asarray(line.get_xdata()).tolist(), np.asarray(line.get_ydata()).tolist()


def _robot_lines(figure: Figure) -> list[Line2D]:
    return [line for line in figure.axes[0].get_lines() if str(line.get_gid()).startswith("robot-")]


def _legend(figure: Figure) -> list[str]:
    legend = figure.axes[0].get_legend()
    assert legend is not None
    return [text.get_text() for text in legend.get_texts()]


def _png_size(png: bytes) -> tuple[int, int]:
    """Width and height from the IHDR chunk, the first after the signature."""
    length, kind = struct.unpack(">I4s", png[8:16])
    assert (length, kind) == (13, b"IHDR")
    width, height = struct.unpack(">II", png[16:24])
    return width, height


def test_the_explored_line_is_the_plans_timeline_with_err_trt_and_completion(paper_plan: Plan) -> None:
    assert (paper_plan.fleet_size, paper_plan.completion_s) == (3, 60.0)
    figure = explored_figure(paper_plan)
    xs, ys = _xy(_line(figure, "explored"))
    assert xs == [p.time_s for p in paper_plan.timeline] == [10.0 * i for i in range(9)]
    assert ys == [100 * p.explored_fraction for p in paper_plan.timeline]
    assert _xy(_line(figure, "err"))[1] == [100 * 0.7] * 2
    assert _xy(_line(figure, "trt"))[0] == [90.0] * 2
    # 18 of the 25 cells (72%) are first explored at t_7, 60 s after deployment.
    assert _xy(_line(figure, "completion")) == ([60.0], [72.0])
    assert _legend(figure) == ["explored", "ERR 70%", "TRT 90 s", "completion 60 s"]
    assert figure.get_suptitle() == "paper-50x50-wheeled: explored area"
    assert figure.axes[0].get_title() == "3 robots, completion 60 s (6 epochs), optimal"
    left, right = figure.axes[0].get_xlim()
    assert left < 0 and right > 90


def test_one_battery_line_per_robot_in_kilojoules_and_the_capacity(paper_plan: Plan) -> None:
    figure = battery_figure(paper_plan)
    lines = _robot_lines(figure)
    assert [line.get_gid() for line in lines] == ["robot-1", "robot-2", "robot-3"]
    for line, robot in zip(lines, paper_plan.robots, strict=True):
        assert _xy(line) == ([p.time_s for p in robot.path], [b / 1000 for b in robot.battery_j])
    assert _xy(_line(figure, "capacity-wheeled"))[1] == [72.0, 72.0]
    assert _xy(_line(figure, "trt"))[0] == [90.0, 90.0]
    assert _legend(figure) == [
        "robot 1 (wheeled)",
        "robot 2 (wheeled)",
        "robot 3 (wheeled)",
        "wheeled capacity 72 kJ",
        "TRT 90 s",
    ]
    # Robot 2 ends with 70,103.8 J of its 72,000.
    assert figure.axes[0].get_title().splitlines()[1] == "lowest battery 70.1 kJ (97.4% of capacity), robot 2"
    # Robots drawn in the same colour differ in line style and marker (greyscale, colour blindness).
    styles = {(line.get_color(), line.get_linestyle(), line.get_marker()) for line in lines}
    assert len({s[0] for s in styles}) == len({s[1] for s in styles}) == len({s[2] for s in styles}) == 3


@pytest.mark.parametrize("name", FIGURE_NAMES)
def test_svg_parses_and_is_the_same_bytes_every_time(paper_plan: Plan, name: str) -> None:
    svg = render_figure(paper_plan, name, "svg")
    assert svg == render_figure(paper_plan, name, "svg")
    root = ET.fromstring(svg)
    assert root.tag == f"{SVG}svg"
    ids = {element.get("id") for element in root.iter()}
    drawn = {"explored": {"explored", "err", "trt", "completion"}, "battery": {"robot-1", "capacity-wheeled"}}
    assert drawn[name] <= ids
    assert b"<dc:date>" not in svg


@pytest.mark.parametrize("name", FIGURE_NAMES)
def test_png_has_the_house_size_and_is_the_same_bytes_every_time(paper_plan: Plan, name: str) -> None:
    png = render_figure(paper_plan, name, "png")
    assert png.startswith(PNG_SIGNATURE)
    assert _png_size(png) == (SIZE_IN[0] * PNG_DPI, SIZE_IN[1] * PNG_DPI) == (1200, 675)
    assert png == render_figure(paper_plan, name, "png")
    assert b"Software" not in png


def test_renders_in_threads_give_the_same_bytes(paper_plan: Plan) -> None:
    """The service renders in a thread pool: the id salt of each SVG must not leak between them."""
    with ThreadPoolExecutor(max_workers=4) as pool:
        svgs = list(pool.map(lambda _: render_figure(paper_plan, "battery", "svg"), range(8)))
    assert len(set(svgs)) == 1


def test_an_infeasible_plan_shows_its_best_effort(paper_plan: Plan) -> None:
    doc = load_example("paper-50x50-wheeled")
    doc["fleet"]["available"] = 2
    plan = plan_mission(parse_scenario(doc))
    assert (plan.status, len(plan.robots), plan.explored_cells) == ("infeasible", 2, 17)
    figure = explored_figure(plan)
    assert _xy(_line(figure, "explored"))[1][-1] == 68.0
    assert not [line for line in figure.axes[0].get_lines() if line.get_gid() == "completion"]
    assert _legend(figure) == ["explored (best effort)", "ERR 70%", "TRT 90 s"]
    assert figure.axes[0].get_title() == "infeasible: best effort of 2 robots explores 68%"


def test_a_plan_without_robots_renders_empty_axes_saying_so(paper_plan: Plan) -> None:
    empty = paper_plan.model_copy(
        update={
            "status": "infeasible",
            "feasible": False,
            "fleet_size": None,
            "completion_s": None,
            "completion_epochs": None,
            "timeline": [],
            "robots": [],
        }
    )
    for figure in (explored_figure(empty), battery_figure(empty)):
        texts = [text.get_text() for text in figure.axes[0].texts]
        assert texts == ["no plan"]
        assert figure.axes[0].get_title() == "infeasible: no plan"
    explored = explored_figure(empty)
    assert [line.get_gid() for line in explored.axes[0].get_lines()] == ["err", "trt"]
    battery = battery_figure(empty)
    assert [line.get_gid() for line in battery.axes[0].get_lines()] == ["capacity-wheeled", "trt"]
    for name in FIGURE_NAMES:
        ET.fromstring(render_figure(empty, name, "svg"))
        assert _png_size(render_figure(empty, name, "png")) == (1200, 675)


def test_a_replans_time_axis_starts_at_its_elapsed_time() -> None:
    scenario = parse_scenario(_corridor())
    parent = plan_mission(scenario)
    robot = parent.robots[0]
    report = {
        "elapsed_s": 20,
        "robots": [
            {
                "robot_id": 1,
                "status": "active",
                "x_m": robot.path[2].x_m,
                "y_m": robot.path[2].y_m,
                "battery_j": robot.battery_j[2],
            }
        ],
    }
    plan = replan_mission(scenario, parent, parse_replan(report))
    explored = explored_figure(plan)
    xs, ys = _xy(_line(explored, "explored"))
    assert xs == [20.0, 30.0, 40.0, 50.0]
    assert ys == [100 * p.explored_fraction for p in plan.timeline]
    assert _xy(_line(explored, "completion"))[0] == [50.0]
    assert 0 < explored.axes[0].get_xlim()[0] < 20
    battery = battery_figure(plan)
    (line,) = _robot_lines(battery)
    assert _xy(line) == ([20.0, 30.0, 40.0, 50.0], [b / 1000 for b in robot.battery_j[2:]])
    assert 0 < battery.axes[0].get_xlim()[0] < 20
    assert explored.axes[0].get_title() == (
        "replan from 20 s: 1 robot, completion 50 s (3 epochs after the replan), optimal"
    )


def test_a_mixed_fleet_has_a_capacity_line_per_profile() -> None:
    doc = _corridor() | {
        "name": "mixed",
        "area": {"width_m": 30, "height_m": 30},
        "target_response_time_s": 50,
        "fleet": {"mix": [{"profile": "wheeled", "available": 1}, {"profile": "quadruped", "available": 1}]},
    }
    plan = plan_mission(parse_scenario(doc))
    assert [(r.robot_id, r.profile) for r in plan.robots] == [(1, "wheeled"), (2, "quadruped")]
    figure = battery_figure(plan)
    assert _xy(_line(figure, "capacity-wheeled"))[1] == [72.0, 72.0]
    assert _xy(_line(figure, "capacity-quadruped"))[1] == [350.0, 350.0]
    assert _legend(figure)[:2] == ["robot 1 (wheeled)", "robot 2 (quadruped)"]
    assert figure.axes[0].get_ylim()[1] > 350


def test_many_robots_are_summarised_per_profile(paper_plan: Plan) -> None:
    count = MANY_ROBOTS + 2
    robots = [paper_plan.robots[i % 3].model_copy(update={"robot_id": i + 1}) for i in range(count)]
    plan = paper_plan.model_copy(update={"robots": robots, "fleet_size": count})
    figure = battery_figure(plan)
    lines = _robot_lines(figure)
    assert len(lines) == count
    assert {line.get_linewidth() for line in lines} == {0.8}
    assert _legend(figure) == [f"{count} robots (wheeled)", "wheeled capacity 72 kJ", "TRT 90 s"]
    # A battery all but empty is told in joules.
    drained = [r.model_copy(update={"battery_j": [*r.battery_j[:-1], 7.0]}) for r in robots]
    title = battery_figure(plan.model_copy(update={"robots": drained})).axes[0].get_title()
    assert title.splitlines()[1] == "lowest battery 7 J (<0.1% of capacity), robot 1"


def test_unknown_names_and_formats_are_refused(paper_plan: Plan) -> None:
    assert FIGURE_NAMES == ("explored", "battery")
    assert FIGURE_FORMATS == {"svg": "image/svg+xml", "png": "image/png"}
    with pytest.raises(ValueError, match="unknown figure 'paths'; the figures are explored, battery"):
        render_figure(paper_plan, "paths", "svg")
    with pytest.raises(ValueError, match="unknown figure format 'pdf'; the formats are svg, png"):
        render_figure(paper_plan, "explored", "pdf")
