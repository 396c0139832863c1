"""Studies in the planner: the grid's order and parameters, dotted and combined paths, every
error named in the request, the table from known outcomes, and the figures drawn from it
(their plotted data is the table's; SVG and PNG render to the same bytes every time)."""

from __future__ import annotations

import copy
import io
import xml.etree.ElementTree as ET
from typing import Any

import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from app.planner import (
    InvalidStudyError,
    PlannerLimits,
    PointError,
    PointOutcome,
    PointPlan,
    Study,
    StudyTable,
    figure_names,
    parse_study,
    plan_mission,
    study_table,
)
from app.planner.output.study_figures import curves_figure, fleet_size_figure, render, study_figure
from app.planner.types.study import CurveValue, StudyCurve

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def base() -> dict[str, Any]:
    """3 x 3 cells of 10 m, 10 s epochs, TRT 40 s: N = 4 instants, 9 free cells."""
    return {
        "name": "small",
        "area": {"width_m": 30, "height_m": 30},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "exploration_rate": 0.5,
        "target_response_time_s": 40,
        "fleet": {"profile": "wheeled", "available": 3},
    }


def request(
    vary: dict[str, list[Any]], scenario: dict[str, Any] | None = None, **extra: Any
) -> dict[str, Any]:
    return {"name": "study", "scenario": scenario or base(), "vary": vary, **extra}


def issues(data: object, limits: PlannerLimits | None = None) -> list[tuple[str, str]]:
    with pytest.raises(InvalidStudyError) as caught:
        parse_study(data, limits)
    assert caught.value.title == "Invalid study"
    return [(issue.pointer, issue.message) for issue in caught.value.issues]


# --- the grid -----------------------------------------------------------------------------------


def test_points_are_the_product_in_the_keys_order_last_key_fastest() -> None:
    study = parse_study(
        request(
            {
                "exploration_rate": [0.5, 0.7, 0.9],
                "target_response_time_s": [40, 50],
                "fleet.profile": ["wheeled", "quadruped"],
            }
        )
    )
    assert [p.index for p in study.points] == list(range(12))
    expected = [
        (err, trt, profile)
        for err in (0.5, 0.7, 0.9)
        for trt in (40, 50)
        for profile in ("wheeled", "quadruped")
    ]
    assert [tuple(p.parameters.values()) for p in study.points] == expected
    assert all(
        list(p.parameters) == ["exploration_rate", "target_response_time_s", "fleet.profile"]
        for p in study.points
    )
    assert [p.choice for p in study.points[:3]] == [(0, 0, 0), (0, 0, 1), (0, 1, 0)]
    assert [p.profile for p in study.points[:2]] == ["wheeled", "quadruped"]
    point = study.points[7]  # 0.7, 50, quadruped
    scenario = study.scenario(point)
    assert (scenario.exploration_rate, scenario.target_response_time_s) == (0.7, 50)
    assert scenario.fleet.profile == "quadruped"  # type: ignore[union-attr]
    assert scenario.fleet.available == 3  # the rest of the fleet is the base's


def test_dotted_paths_set_nested_fields_and_create_missing_objects() -> None:
    given = base()
    untouched = copy.deepcopy(given)
    study = parse_study(request({"area.width_m": [30, 50], "solver.time_limit_s": [5]}, given))
    documents = [study.document(p) for p in study.points]
    assert [d["area"] for d in documents] == [
        {"width_m": 30, "height_m": 30},
        {"width_m": 50, "height_m": 30},
    ]
    assert all(d["solver"] == {"time_limit_s": 5} for d in documents)
    assert given == untouched  # the base is never changed
    assert documents[0]["fleet"] is study.request.scenario["fleet"]  # what a point does not change is shared
    assert [study.scenario(p).solver.time_limit_s for p in study.points] == [5, 5]


def test_a_combined_key_sets_its_paths_together() -> None:
    key = "area.width_m,area.height_m,target_response_time_s"
    study = parse_study(request({key: [[30, 30, 40], [40, 20, 60]]}))
    assert [p.parameters for p in study.points] == [{key: [30, 30, 40]}, {key: [40, 20, 60]}]
    second = study.scenario(study.points[1])
    assert (second.area.width_m, second.area.height_m, second.target_response_time_s) == (40, 20, 60)  # type: ignore[union-attr]
    assert figure_names(study) == ["fleet_size-area.width_m"]


def test_figure_names_leave_the_profile_to_the_lines_and_add_curves() -> None:
    vary = {"exploration_rate": [0.5, 0.7], "fleet.profile": ["wheeled", "quadruped"]}
    study = parse_study(request(vary, curves={"fleet_sizes": [1, 2]}))
    assert figure_names(study) == ["fleet_size-exploration_rate", "curves"]
    alone = parse_study(request({"fleet.profile": ["wheeled", "quadruped"]}))
    assert figure_names(alone) == ["fleet_size-fleet.profile"]
    assert study.curve_fleet_sizes == [1, 2]


# --- every error names its field ---------------------------------------------------------------

MIXED = {"mix": [{"profile": "wheeled", "available": 2}, {"profile": "quadruped", "available": 1}]}


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (
            request({"exploration_rate": [0.5, 0.7, 1.5]}),
            [("/vary/exploration_rate/2", "Input should be less than or equal to 1")],
        ),
        (
            request({"cell_size_m": [10, 20]}, {**base(), "exploration_rate": 3}),
            [("/scenario/exploration_rate", "Input should be less than or equal to 1")],
        ),
        (
            request({"fleet.available": [1, 2]}, {**base(), "fleet": MIXED}),
            [
                (
                    "/vary/fleet.available",
                    "the base scenario's fleet is a mix (fleet.mix), which has no available; vary fleet "
                    "with whole fleet objects instead",
                )
            ],
        ),
        (
            request({"exploration_rate.x": [1]}),
            [
                (
                    "/vary/exploration_rate.x",
                    "exploration_rate is not an object in the base scenario, so exploration_rate.x "
                    "cannot be set",
                )
            ],
        ),
        (
            request({"Fleet": [1]}),
            [
                (
                    "/vary/Fleet",
                    "not a dotted path of scenario fields (e.g. fleet.profile; several joined by commas)",
                )
            ],
        ),
        (
            request({"fleet": [{"profile": "wheeled", "available": 1}], "fleet.available": [2]}),
            [("/vary/fleet.available", "sets fleet.available, which key 'fleet' sets too")],
        ),
        (
            request({"area.width_m,area.height_m": [[30, 30], [40]]}),
            [("/vary/area.width_m,area.height_m/1", "give a list of 2 values, one for each path of the key")],
        ),
        (
            request({"exploration_rate": [0.5, 0.7, 0.5]}),
            [("/vary/exploration_rate/2", "the same value as item 0")],
        ),
        (
            request({"area.width_m,area.height_m": [[30, 30], [30, -1]]}),
            [("/vary/area.width_m,area.height_m/1/1", "Input should be greater than 0")],
        ),
        (
            request({"area": [{"width_m": 30, "height_m": 30}, {"width_m": 30}]}),
            [("/vary/area/1", "area.height_m: field required")],
        ),
        (
            {"name": "", "scenario": base(), "vary": {}, "extra": 1},
            [
                ("/name", "String should have at least 1 character"),
                ("/vary", "Dictionary should have at least 1 item after validation, not 0"),
                ("/extra", "unknown field"),
            ],
        ),
        (
            request({"exploration_rate": []}),
            [("/vary/exploration_rate", "List should have at least 1 item after validation, not 0")],
        ),
        (
            request({"exploration_rate": [0.5]}, curves={"fleet_sizes": [1, 2, 1]}),
            [("/curves/fleet_sizes/2", "the same fleet size as item 0")],
        ),
        (
            request({"exploration_rate": [0.5]}, curves={"fleet_sizes": [1, 0, True]}),
            [
                ("/curves/fleet_sizes/1", "Input should be greater than or equal to 1"),
                ("/curves/fleet_sizes/2", "Input should be a valid integer, not true or false"),
            ],
        ),
        (
            request(
                {"exploration_rate": [0.5, 0.7]}, {**base(), "fleet": MIXED}, curves={"fleet_sizes": [1]}
            ),
            [
                (
                    "/curves",
                    "the fleet of point(s) 0, 1 is a mix: coverage curves are for a fleet of one profile "
                    "(vary fleet.profile instead)",
                )
            ],
        ),
    ],
)
def test_each_error_names_its_field(data: object, expected: list[tuple[str, str]]) -> None:
    assert issues(data) == expected


def test_a_problem_of_some_values_of_one_key_names_those_values() -> None:
    # No epoch_s: the epoch is cell_size_m / speed_mps, and TRT 40 s is shorter than 50 s.
    scenario = {**base(), "epoch_s": None}
    del scenario["epoch_s"]
    found = issues(request({"cell_size_m": [10, 50], "exploration_rate": [0.5, 0.7]}, scenario))
    assert found == [
        ("/vary/cell_size_m/1", "target_response_time_s: 40 s is shorter than one epoch (50 s)"),
    ]


def test_a_problem_of_a_combination_names_the_point() -> None:
    scenario = {**base(), "target_response_time_s": 15}
    del scenario["epoch_s"]
    # Epoch = cell / speed: 10, 5, 20 (too long for TRT 15 s) and 10 s.
    found = issues(request({"cell_size_m": [10, 20], "speed_mps": [1, 2]}, scenario))
    assert found == [
        (
            "/vary",
            "point 2 (cell_size_m = 20, speed_mps = 1): target_response_time_s: 15 s is shorter than one "
            "epoch (20 s)",
        )
    ]


def test_the_limits_on_points_and_curve_sizes_name_vary_and_curves() -> None:
    limits = PlannerLimits(max_study_points=5, max_curve_fleet_sizes=2, max_fleet_size=4)
    found = issues(
        request(
            {"exploration_rate": [0.5, 0.6, 0.7], "fleet.available": [1, 2]},
            curves={"fleet_sizes": [1, 2, 5]},
        ),
        limits,
    )
    assert found == [
        ("/vary", "6 points (3 x 2); this service's limit is 5 (max_study_points)"),
        ("/curves/fleet_sizes", "3 fleet sizes; this service's limit is 2 (max_curve_fleet_sizes)"),
        ("/curves/fleet_sizes/2", "5 robots; this service's limit is 4 (max_fleet_size)"),
    ]


def test_a_point_above_a_size_limit_names_the_value() -> None:
    limits = PlannerLimits(max_grid_cells=50)
    found = issues(request({"area.width_m": [30, 300]}), limits)
    assert found == [
        (
            "/vary/area.width_m/1",
            "cell_size_m: the area spans 30 x 3 = 90 cells of 10 m (use larger cells); this service's limit "
            "is 50 (max_grid_cells)",
        )
    ]


# --- the table ----------------------------------------------------------------------------------


def _plan(**fields: Any) -> PointPlan:
    values: dict[str, Any] = {
        "status": "optimal",
        "feasible": True,
        "fleet_size": 2,
        "fleet_size_proven_minimal": True,
        "fleet_size_lower_bound": 2,
        "exploration_rate": 0.5,
        "completion_s": 20.0,
        "explored_fraction": 0.555556,
        "time_limit_reached": False,
    }
    return PointPlan(**{**values, **fields})


def _three_by_two() -> Study:
    return parse_study(
        request({"exploration_rate": [0.5, 0.7, 0.9], "fleet.profile": ["wheeled", "quadruped"]})
    )


def _outcomes() -> list[PointOutcome]:
    infeasible = _plan(
        status="infeasible", feasible=False, fleet_size=None, fleet_size_proven_minimal=False,
        fleet_size_lower_bound=4, completion_s=None, explored_fraction=0.777778,
    )  # fmt: skip
    return [
        PointOutcome("succeeded", _plan()),
        PointOutcome("succeeded", _plan()),
        PointOutcome("succeeded", _plan(fleet_size=3, fleet_size_lower_bound=3, explored_fraction=0.777778)),
        PointOutcome(
            "succeeded",
            _plan(status="feasible", fleet_size=3, fleet_size_proven_minimal=False, fleet_size_lower_bound=2),
        ),
        PointOutcome("succeeded", infeasible),
        PointOutcome("failed", error=PointError(title="Planning time limit exceeded", detail="budget")),
    ]


def test_the_table_shows_each_points_outcome() -> None:
    study = _three_by_two()
    table = study_table(study, _outcomes())
    rows = table.rows
    assert [r.fleet_size for r in rows] == [2, 2, 3, 3, None, None]
    assert [r.fleet_size_proven_minimal for r in rows] == [True, True, True, False, False, None]
    assert [r.plan_status for r in rows] == ["optimal", "optimal", "optimal", "feasible", "infeasible", None]
    assert [r.status for r in rows] == ["succeeded"] * 5 + ["failed"]
    assert [r.explored_percent for r in rows] == [55.5556, 55.5556, 77.7778, 55.5556, 77.7778, None]
    assert rows[5].error == PointError(title="Planning time limit exceeded", detail="budget")
    assert rows[3].parameters == {"exploration_rate": 0.7, "fleet.profile": "quadruped"}
    assert rows[3].profile == "quadruped"
    assert table.parameters == ["exploration_rate", "fleet.profile"]
    assert table.status == "succeeded"  # every point finished, one of them failed
    assert (table.progress.total, table.progress.finished, table.progress.failed) == (6, 6, 1)
    assert table.figures == ["fleet_size-exploration_rate"]


def test_the_status_of_a_study_comes_from_its_points() -> None:
    study = _three_by_two()
    queued = [PointOutcome("queued")] * 6
    assert study_table(study, queued).status == "queued"
    running = [PointOutcome("running"), *queued[1:]]
    assert study_table(study, running).status == "running"
    assert study_table(study, running, canceled=True).status == "canceling"
    ended = [PointOutcome("succeeded", _plan()), *[PointOutcome("canceled")] * 5]
    assert study_table(study, ended, canceled=True).status == "canceled"
    progress = study_table(study, running).progress
    assert (progress.running, progress.queued, progress.finished) == (1, 5, 0)
    with pytest.raises(ValueError, match="5 outcomes for 6 points"):
        study_table(study, queued[:5])


def test_the_table_of_a_planned_point_is_its_plans() -> None:
    # 3 x 3 cells, N = 4: one robot explores at most 4 cells, two at most 7 >= K = 5, so the
    # answer is 2 robots, proven by the time bound.
    study = parse_study(request({"exploration_rate": [0.5]}))
    plan = plan_mission(study.scenario(study.points[0]))
    row = study_table(study, [PointOutcome.planned(plan)]).rows[0]
    assert (row.fleet_size, row.fleet_size_proven_minimal, row.plan_status) == (2, True, "optimal")
    assert row.completion_s == plan.completion_s == 20
    assert row.explored_percent == round(plan.explored_fraction * 100, 4)
    assert row.curves is None


# --- the figures --------------------------------------------------------------------------------


def _lines(figure: Figure) -> dict[str, Line2D]:
    return {line.get_gid(): line for axes in figure.axes for line in axes.get_lines() if line.get_gid()}


def _xy(line: Line2D) -> list[tuple[float, float]]:
    return list(zip(map(float, line.get_xdata()), map(float, line.get_ydata()), strict=True))  # type: ignore[arg-type]


def test_the_fleet_size_figure_plots_the_table() -> None:
    table = study_table(_three_by_two(), _outcomes())
    figure = fleet_size_figure(table, "exploration_rate")
    lines = _lines(figure)
    assert _xy(lines["wheeled|feasible"]) == [(0.5, 2), (0.7, 3)]
    assert _xy(lines["wheeled|not proven"]) == []
    assert _xy(lines["wheeled|infeasible"]) == [(0.9, 4)]  # one above the largest size
    assert _xy(lines["quadruped|feasible"]) == [(0.5, 2), (0.7, 3)]
    assert _xy(lines["quadruped|not proven"]) == [(0.7, 3)]
    assert lines["quadruped|not proven"].get_markerfacecolor() == "white"
    assert _xy(lines["quadruped|infeasible"]) == []  # failed: not drawn
    axes = figure.axes[0]
    assert axes.get_xlabel() == "exploration_rate"
    assert axes.get_title() == "5 of 6 points planned; hollow: not proven minimal; x: infeasible"
    labels = [t.get_text() for t in axes.get_legend().get_texts()]  # type: ignore[union-attr]
    assert labels == ["wheeled", "quadruped", "not proven minimal", "infeasible (drawn at 4)"]


def test_the_lines_of_a_figure_are_the_other_keys_combinations_and_strings_are_categories() -> None:
    study = parse_study(request({"solver.formulation": ["default", "paper"], "exploration_rate": [0.5, 0.7]}))
    outcomes = [PointOutcome("succeeded", _plan(fleet_size=size)) for size in (2, 3, 1, 3)]
    figure = study_figure(study_table(study, outcomes), "fleet_size-solver.formulation")
    lines = _lines(figure)
    assert _xy(lines["wheeled, ERR = 0.5|feasible"]) == [(0, 2), (1, 1)]
    assert _xy(lines["wheeled, ERR = 0.7|feasible"]) == [(0, 3), (1, 3)]
    assert [t.get_text() for t in figure.axes[0].get_xticklabels()] == ["default", "paper"]


def _curve(size: int, found: list[int], bound: list[int], free: int = 9) -> StudyCurve:
    return StudyCurve(
        fleet_size=size,
        profile="wheeled",
        proven=found == bound,
        time_limit_reached=False,
        message="",
        values=[
            CurveValue(
                instant=i + 1,
                time_s=10.0 * i,
                explored_cells=f,
                explored_percent=round(100 * f / free, 4),
                upper_bound_cells=b,
                upper_bound_percent=round(100 * b / free, 4),
            )
            for i, (f, b) in enumerate(zip(found, bound, strict=True))
        ],
    )


def _curves_table() -> StudyTable:
    study = parse_study(request({"fleet.profile": ["wheeled", "quadruped"]}, curves={"fleet_sizes": [1, 2]}))
    curves = [_curve(1, [1, 2, 3, 4], [1, 2, 3, 4]), _curve(2, [1, 3, 4, 6], [1, 3, 5, 7])]
    return study_table(study, [PointOutcome("succeeded", _plan(curves=curves)), PointOutcome("running")])


def test_the_curves_figure_plots_each_points_curves() -> None:
    table = _curves_table()
    figure = curves_figure(table)
    panels = [axes for axes in figure.axes if axes.get_visible() and axes.get_lines()]
    assert len(panels) == 1  # the running point has no curves yet
    assert panels[0].get_title() == "#0 wheeled"
    lines = _lines(figure)
    percent = [round(100 * n / 9, 4) for n in (1, 3, 4, 6)]
    assert _xy(lines["found|2"]) == list(zip([0.0, 1.0, 2.0, 3.0], percent, strict=True))
    assert _xy(lines["found|1"])[-1] == (3.0, round(400 / 9, 4))
    assert "bound|1" not in lines  # proven: the bound is the curve
    assert _xy(lines["bound|2"])[-1] == (3.0, round(700 / 9, 4))
    assert lines["found|2"].get_linestyle() == "-"
    assert lines["bound|2"].get_linestyle() == "--"
    err = [line for line in panels[0].get_lines() if not line.get_gid()]
    assert [float(line.get_ydata()[0]) for line in err] == [50.0]  # type: ignore[index]
    assert "1 of 2 points have curves" in figure.get_suptitle()


def test_figures_render_the_same_bytes_every_time() -> None:
    table = _curves_table()
    for name in table.figures:
        svg = render(study_figure(table, name), "svg")
        assert svg == render(study_figure(table, name), "svg")
        root = ET.parse(io.BytesIO(svg)).getroot()
        assert root.tag == "{http://www.w3.org/2000/svg}svg"
        assert b"<dc:date>" not in svg
        png = render(study_figure(table, name), "png")
        assert png.startswith(PNG_SIGNATURE)
        assert png == render(study_figure(table, name), "png")
    with pytest.raises(KeyError):
        study_figure(table, "fleet_size-speed_mps")
