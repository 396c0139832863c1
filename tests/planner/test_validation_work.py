"""A request's validation work is counted before rasterising and bounded (max_validation_work):
a mission's alone, a study's points together; a study's points stop at the first failing ones.
"Without rasterising" is proven by counting the calls that rasterise, never by timing them."""

from __future__ import annotations

import copy
import random
from fractions import Fraction
from typing import Any

import pytest

from app.planner import (
    MAX_FAILING_POINTS,
    InvalidStudyError,
    LimitExceededError,
    PlannerLimits,
    check_points,
    parse_scenario,
    parse_study,
    scenario_work,
    validate_scenario,
)
from app.planner.compile import grid as grid_module
from app.planner.compile import work as work_module
from app.planner.compile.energy import tx_power_w
from app.planner.compile.instance import build_instance
from app.planner.study import grid as study_grid
from app.planner.types.profiles import builtin_profiles

# base_scenario (tests/planner/conftest.py): a 3 x 3 rectangle, no obstacles, one profile:
# 9 point tests to rasterise and 9 cells of CELL_UNITS.
BASE_WORK = 9 + 9 * work_module.CELL_UNITS


class Calls:
    """Counts the calls of a function it wraps."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, owner: object, name: str) -> None:
        self.count = 0
        wrapped = getattr(owner, name)

        def counting(*args: Any, **kwargs: Any) -> Any:
            self.count += 1
            return wrapped(*args, **kwargs)

        monkeypatch.setattr(owner, name, counting)


def _study(base: dict[str, Any], vary: dict[str, list[Any]]) -> dict[str, Any]:
    return {"name": "work", "scenario": base, "vary": vary}


def _rates(points: int) -> list[float]:
    return [round(0.1 + 0.8 * i / points, 4) for i in range(points)]


def test_a_scenarios_work_counts_its_grid_cells_obstacles_and_input(base_scenario: dict[str, Any]) -> None:
    assert scenario_work(parse_scenario(base_scenario), PlannerLimits()).total == BASE_WORK
    base_scenario["obstacles"] = [{"x_m": 20, "y_m": 20, "width_m": 10, "height_m": 10}]
    base_scenario["blocked_cells"] = [[1, 1], [2, 0]]
    base_scenario["base_station"] = {"x_m": 5, "y_m": 5}
    work = scenario_work(parse_scenario(base_scenario), PlannerLimits())
    # The obstacle's window is 3 x 3 cells (its box widened by a cell each side, within the grid).
    assert work.raster == 9 + 9
    assert work.cells == 9 * (work_module.CELL_UNITS + work_module.ENTRY_CELL_UNITS)
    assert work.listed == 2 * work_module.BLOCKED_CELL_UNITS + work_module.OBSTACLE_UNITS
    # Free cells are counted up to max_cells (they are known only after rasterising).
    assert scenario_work(parse_scenario(base_scenario), PlannerLimits(max_cells=4)).cells == 4 * (
        work_module.CELL_UNITS + work_module.ENTRY_CELL_UNITS
    )


def test_every_scenario_within_the_other_limits_is_within_the_default_budget() -> None:
    """The default budget refuses no mission the other default limits admit: the worst of each
    term together (a mix of 8 entries with a base station) stays under it."""
    limits = PlannerLimits()
    worst = (
        limits.max_raster_work
        + limits.max_cells * (work_module.CELL_UNITS + 8 * work_module.ENTRY_CELL_UNITS)
        + limits.max_polygon_vertices * work_module.POSITION_UNITS
        + limits.max_blocked_cells * work_module.BLOCKED_CELL_UNITS
        + limits.max_obstacles * work_module.OBSTACLE_UNITS
    )
    assert worst < limits.max_validation_work


def test_a_mission_over_the_budget_is_refused_before_rasterising(
    base_scenario: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    validate_scenario(parse_scenario(base_scenario), limits=PlannerLimits(max_validation_work=BASE_WORK))
    rectangle = Calls(monkeypatch, grid_module, "_rectangle_free")
    with pytest.raises(LimitExceededError) as info:
        validate_scenario(
            parse_scenario(base_scenario), limits=PlannerLimits(max_validation_work=BASE_WORK - 1)
        )
    assert rectangle.count == 0
    [issue] = info.value.issues
    assert issue.pointer == "/cell_size_m"
    assert issue.message == (
        f"validating this scenario takes {BASE_WORK} work units (rasterising 9, free cells 360, "
        "positions 0, blocked cells, obstacles and profile items 0); this service's limit is "
        f"{BASE_WORK - 1} (max_validation_work)"
    )


def test_a_study_within_the_per_scenario_limits_but_over_the_budget_together_is_refused_unrasterised(
    base_scenario: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """40 points, each far within every per-scenario limit: together 40 x BASE_WORK units. At that
    budget the study passes; one unit less, it is refused naming /vary, the limit and the count,
    without rasterising a single point."""
    data = _study(base_scenario, {"exploration_rate": _rates(40)})
    assert len(parse_study(data, PlannerLimits(max_validation_work=40 * BASE_WORK)).points) == 40
    rectangle = Calls(monkeypatch, grid_module, "_rectangle_free")
    polygon = Calls(monkeypatch, grid_module, "_polygon_free")
    with pytest.raises(InvalidStudyError) as info:
        parse_study(data, PlannerLimits(max_validation_work=40 * BASE_WORK - 1))
    assert rectangle.count == polygon.count == 0
    [issue] = info.value.issues
    assert issue.pointer == "/vary"
    assert issue.message == (
        f"the first 40 of the study's 40 points take {40 * BASE_WORK} units of validation work "
        f"together (point 39 alone {BASE_WORK}: rasterising, free cells, positions, blocked cells and "
        "obstacles); use fewer points, larger cells or smaller areas; this service's limit is "
        f"{40 * BASE_WORK - 1} (max_validation_work)"
    )


def test_a_study_far_over_the_budget_stops_parsing_points_once_over_it(
    base_scenario: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    parsed = Calls(monkeypatch, study_grid, "parse_scenario")
    data = _study(base_scenario, {"exploration_rate": _rates(100)})
    with pytest.raises(InvalidStudyError) as info:
        parse_study(data, PlannerLimits(max_validation_work=10 * BASE_WORK))
    assert parsed.count == 11, "the 11th point takes the study over: no later point is parsed"
    assert info.value.issues[0].message.startswith(
        f"the first 11 of the study's 100 points take {11 * BASE_WORK} units"
    )


def test_parsing_stops_after_the_first_failing_points(
    base_scenario: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """20 points whose values are each invalid: the first MAX_FAILING_POINTS are reported, with
    how many were not checked, and no later point is parsed."""
    parsed = Calls(monkeypatch, study_grid, "parse_scenario")
    data = _study(base_scenario, {"exploration_rate": [1.5 + i for i in range(20)]})
    with pytest.raises(InvalidStudyError) as info:
        parse_study(data)
    assert parsed.count == MAX_FAILING_POINTS == 5
    assert [(i.pointer, i.message) for i in info.value.issues] == [
        *[(f"/vary/exploration_rate/{i}", "Input should be less than or equal to 1") for i in range(5)],
        ("/vary", "15 more point(s) were not checked: validation stops after the first 5 failing points"),
    ]


def test_validating_points_stops_after_the_first_failing_points(
    base_scenario: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Points that parse but fail when compiled (each start outside the area): 5 are compiled and
    reported, the other 15 never rasterised."""
    data = _study(base_scenario, {"start.x_m": [100 + i for i in range(20)]})
    study = parse_study(data)
    rectangle = Calls(monkeypatch, grid_module, "_rectangle_free")
    with pytest.raises(InvalidStudyError) as info:
        check_points(study, lambda point: validate_scenario(study.scenario(point)))
    assert rectangle.count == 5
    assert [(i.pointer, i.message) for i in info.value.issues] == [
        *[(f"/vary/start.x_m/{i}", f"start: ({100 + i:g}, 5) m is outside the area") for i in range(5)],
        ("/vary", "15 more point(s) were not checked: validation stops after the first 5 failing points"),
    ]


def test_a_problem_of_the_base_is_still_the_bases_when_the_check_stops_early(
    base_scenario: dict[str, Any],
) -> None:
    base_scenario["start"] = {"x_m": 500, "y_m": 5}
    study = parse_study(_study(base_scenario, {"exploration_rate": _rates(20)}))
    with pytest.raises(InvalidStudyError) as info:
        check_points(study, lambda point: validate_scenario(study.scenario(point)))
    assert [(i.pointer, i.message) for i in info.value.issues] == [
        ("/scenario/start", "(500, 5) m is outside the area"),
        ("/vary", "15 more point(s) were not checked: validation stops after the first 5 failing points"),
    ]


def test_fewer_failing_points_than_the_stop_are_located_as_before(base_scenario: dict[str, Any]) -> None:
    """Four of eight points fail: every point is checked, and the values are located as always
    (no note of unchecked points)."""
    study = parse_study(_study(base_scenario, {"start.x_m": [5, 15, 25, 100, 5.5, 200, 300, 400]}))
    with pytest.raises(InvalidStudyError) as info:
        check_points(study, lambda point: validate_scenario(study.scenario(point)))
    assert [i.pointer for i in info.value.issues] == [f"/vary/start.x_m/{i}" for i in (3, 5, 6, 7)]


def test_a_valid_study_parses_to_the_same_points_as_without_a_budget(base_scenario: dict[str, Any]) -> None:
    data = _study(base_scenario, {"exploration_rate": [0.5, 0.9], "fleet.profile": ["wheeled", "quadruped"]})
    tight = parse_study(data, PlannerLimits(max_validation_work=4 * BASE_WORK))
    loose = parse_study(data)
    assert [(p.index, p.parameters, p.scenario) for p in tight.points] == [
        (p.index, p.parameters, p.scenario) for p in loose.points
    ]
    assert check_points(tight, lambda point: point.index) == [0, 1, 2, 3]


def test_a_mix_with_too_many_compositions_is_refused_at_validation(base_scenario: dict[str, Any]) -> None:
    base_scenario["fleet"] = {
        "mix": [{"profile": "wheeled", "available": 9}, {"profile": "quadruped", "available": 9}]
    }
    validate_scenario(parse_scenario(base_scenario), limits=PlannerLimits(max_compositions=99))
    with pytest.raises(LimitExceededError) as info:
        validate_scenario(parse_scenario(base_scenario), limits=PlannerLimits(max_compositions=98))
    assert [(i.pointer, i.message) for i in info.value.issues] == [
        (
            "/fleet/mix",
            "99 compositions (the product of each entry's available + 1, less one); this service's "
            "limit is 98 (max_compositions)",
        )
    ]


@pytest.mark.parametrize("exponent", [0, 2, 3, 2.5, 9.7, 10])
def test_the_base_stations_energies_are_the_exact_definition_rounded_once(
    base_scenario: dict[str, Any], exponent: float
) -> None:
    """The integer arithmetic of tx_ratios gives, for every cell and fleet entry, the float of
    (P_SEN + tx_power_w) * epoch_s computed with Fractions cell by cell."""
    rng = random.Random(exponent)
    base_scenario.update(
        area={"width_m": 97.3, "height_m": 61.1},
        cell_size_m=7.3,
        speed_mps=1.1,
        epoch_s=None,
        start={"x_m": 1, "y_m": 1},
        target_response_time_s=300,
        base_station={
            "x_m": round(rng.uniform(-50, 150), 3),
            "y_m": round(rng.uniform(-50, 150), 3),
            "reference_distance_m": round(rng.uniform(0.5, 60), 2),
            "path_loss_exponent": exponent,
        },
        fleet={"mix": [{"profile": "wheeled", "available": 2}, {"profile": "quadruped", "available": 1}]},
    )
    del base_scenario["epoch_s"]
    scenario = parse_scenario(base_scenario)
    instance = build_instance(scenario)
    bs = scenario.base_station
    assert bs is not None and bs.x_m is not None and bs.y_m is not None
    profiles = builtin_profiles()
    s = Fraction(repr(scenario.cell_size_m))
    for kind in instance.kinds:
        profile = profiles[kind.name]
        expected = [
            float(
                (
                    Fraction(repr(profile.sensing_w))
                    + tx_power_w(
                        profile,
                        ((c + Fraction(1, 2)) * s, (r + Fraction(1, 2)) * s),
                        (bs.x_m, bs.y_m),
                        bs.reference_distance_m,
                        bs.path_loss_exponent,
                    )
                )
                * instance.epoch
            )
            for c, r in instance.grid.cells
        ]
        assert kind.energy.explore_j == expected


def test_the_worst_case_study_of_the_bench_is_refused_by_its_count() -> None:
    """bench/validation_cost.py's 100-point study: each point within every per-scenario limit,
    together far above the default budget; refused after a few points are parsed."""
    from bench.validation_cost import worst_study

    data = worst_study()
    with pytest.raises(InvalidStudyError) as info:
        parse_study(copy.deepcopy(data))
    [issue] = info.value.issues
    assert issue.pointer == "/vary"
    assert "(max_validation_work)" in issue.message
    assert "of the study's 100 points" in issue.message


def test_the_base_stations_energies_cost_no_exact_arithmetic_per_cell_and_entry(
    base_scenario: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A mix of 8 entries with a base station: the exact decimals the energy model reads are the
    same few for 9 cells and for 900 with an even path-loss exponent, and one more per cell (its
    floating-point power), not per cell and entry, with an odd one. They were 5 per cell and
    entry: 4 s of CPU for 10,000 cells and 8 entries."""
    from app.planner.compile import energy as energy_module

    def exact_calls(side_cells: int, exponent: float) -> int:
        calls = Calls(monkeypatch, energy_module, "exact")
        data = copy.deepcopy(base_scenario)
        data.update(
            area={"width_m": 10 * side_cells, "height_m": 10 * side_cells},
            base_station={
                "x_m": 3.3,
                "y_m": 7.7,
                "reference_distance_m": 1.3,
                "path_loss_exponent": exponent,
            },
            fleet={
                "mix": [
                    {
                        "profile": {**builtin_profiles()["wheeled"].model_dump(), "name": f"w{i}"},
                        "available": 1,
                    }
                    for i in range(8)
                ]
            },
        )
        build_instance(parse_scenario(data))
        monkeypatch.undo()
        return calls.count

    assert exact_calls(3, 2) == exact_calls(30, 2)
    assert exact_calls(30, 3) - exact_calls(3, 3) == 900 - 9


def test_an_inline_profiles_motion_points_and_components_count(base_scenario: dict[str, Any]) -> None:
    profile = builtin_profiles()["wheeled"].model_dump()
    profile.update(
        name="many-points",
        motion_w_at_mps=[[0.01 * (i + 1), 7.4] for i in range(150)],
        sensing_components_w={"lidar": 1.0, "camera": 2.0},
    )
    base_scenario["fleet"] = {"profile": profile, "available": 2}
    work = scenario_work(parse_scenario(base_scenario), PlannerLimits())
    assert work.listed == (150 + 2) * work_module.PROFILE_ITEM_UNITS
