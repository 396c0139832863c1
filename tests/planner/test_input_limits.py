"""Hostile input: every size limit at its value passes and one above fails with the field's pointer,
before any rasterising; non-finite numbers are refused everywhere; the JSON schema says what the
validators enforce; antimeridian areas; models too large to build."""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import pyomo.environ as pyo
import pytest
from pydantic import ValidationError
from pyomo.repn import generate_standard_repn

from app.config import Settings
from app.planner import (
    InvalidProfileError,
    InvalidScenarioError,
    LimitExceededError,
    PlannerLimits,
    parse_profile,
    parse_scenario,
    plan_mission,
    plan_to_geojson,
    validate_scenario,
)
from app.planner.compile import grid as grid_module
from app.planner.compile.bounds import exploration_bound
from app.planner.compile.instance import build_instance
from app.planner.exact.flow_model import build_flow_model
from app.planner.exact.model_size import flow_model_terms, robot_model_terms
from app.planner.exact.robot_model import build_model
from app.planner.types.profiles import EnergyProfile, builtin_profiles
from app.planner.types.scenario import Scenario
from tests.planner.schema_subset import admits


def _pointer_and_message(exc: InvalidScenarioError) -> tuple[str, str]:
    assert len(exc.issues) == 1, exc.issues
    return exc.issues[0].pointer, exc.issues[0].message


def _refused(data: dict[str, Any], limits: PlannerLimits) -> tuple[str, str]:
    """The one issue of the LimitExceededError that validation raises for ``data``."""
    with pytest.raises(LimitExceededError) as info:
        validate_scenario(parse_scenario(data, limits), limits=limits)
    return _pointer_and_message(info.value)


def _box(x: float, y: float, w: float = 10, h: float = 10) -> dict[str, float]:
    return {"x_m": x, "y_m": y, "width_m": w, "height_m": h}


def _ring(lon: float, lat: float, d: float = 0.0001) -> list[list[float]]:
    return [[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d], [lon, lat]]


def _polygon_scenario(base: dict[str, Any], obstacles: int = 0) -> dict[str, Any]:
    data = copy.deepcopy(base)
    del data["start"]
    data["area"] = {"polygon": {"type": "Polygon", "coordinates": [_ring(2.15, 41.4, 0.0004)]}}
    data["obstacles"] = [
        {"type": "Polygon", "coordinates": [_ring(2.1502 + 0.0001 * i, 41.4002, 0.00005)]}
        for i in range(obstacles)
    ]
    return data


# --- each cap: at the limit passes, one above fails with the pointer -------------------------


def test_obstacles_at_and_above_the_limit(base_scenario: dict[str, Any]) -> None:
    base_scenario["obstacles"] = [_box(20, 20), _box(20, 0), _box(0, 20)]
    validate_scenario(parse_scenario(base_scenario, PlannerLimits(max_obstacles=3)))
    assert _refused(base_scenario, PlannerLimits(max_obstacles=2)) == (
        "/obstacles",
        "3 obstacles; this service's limit is 2 (max_obstacles)",
    )


def test_blocked_cells_at_and_above_the_limit(base_scenario: dict[str, Any]) -> None:
    base_scenario["blocked_cells"] = [[1, 1], [2, 2], [2, 2]]  # duplicates count: they are input
    validate_scenario(parse_scenario(base_scenario, PlannerLimits(max_blocked_cells=3)))
    assert _refused(base_scenario, PlannerLimits(max_blocked_cells=2)) == (
        "/blocked_cells",
        "3 blocked cells; this service's limit is 2 (max_blocked_cells)",
    )


def test_polygon_positions_count_area_and_obstacle_rings_together(base_scenario: dict[str, Any]) -> None:
    data = _polygon_scenario(base_scenario, obstacles=2)  # 5 + 5 + 5 positions
    validate_scenario(parse_scenario(data, PlannerLimits(max_polygon_vertices=15)))
    assert _refused(data, PlannerLimits(max_polygon_vertices=14)) == (
        "/obstacles/1/coordinates",
        "15 polygon positions (area and obstacle rings together) up to here; this service's limit "
        "is 14 (max_polygon_vertices)",
    )
    assert _refused(data, PlannerLimits(max_polygon_vertices=4))[0] == "/area/polygon/coordinates"


def test_rectangle_grid_cells_at_and_above_the_limit(base_scenario: dict[str, Any]) -> None:
    validate_scenario(parse_scenario(base_scenario, PlannerLimits(max_grid_cells=9)))
    assert _refused(base_scenario, PlannerLimits(max_grid_cells=8)) == (
        "/cell_size_m",
        "the area spans 3 x 3 = 9 cells of 10 m (use larger cells); this service's limit is 8 "
        "(max_grid_cells)",
    )


def test_polygon_grid_cells_are_checked_before_rasterising(
    base_scenario: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    data = _polygon_scenario(base_scenario)  # 0.0004 deg square: 34 m x 45 m, 4 x 5 cells of 10 m
    limits = PlannerLimits(max_grid_cells=20)
    assert build_instance(parse_scenario(data), limits=limits).grid.cols * 5 == 20

    def no_rasterising(*_: object) -> None:
        raise AssertionError("rasterised before the grid limit was checked")

    monkeypatch.setattr(grid_module, "intersects_xy", no_rasterising)
    pointer, message = _refused(data, PlannerLimits(max_grid_cells=19))
    assert pointer == "/cell_size_m"
    assert message.startswith("the area spans 4 x 5 = 20 cells of 10 m")


def test_raster_work_counts_grid_cells_and_obstacle_windows(base_scenario: dict[str, Any]) -> None:
    # 3 x 3 grid (9 tests) + the obstacle's window, its box widened by a cell each side: 3 x 3.
    base_scenario["obstacles"] = [_box(20, 20)]
    validate_scenario(parse_scenario(base_scenario), limits=PlannerLimits(max_raster_work=18))
    assert _refused(base_scenario, PlannerLimits(max_raster_work=17)) == (
        "/obstacles",
        "1 obstacles over a 3 x 3 grid take 18 point tests to rasterise (use fewer or smaller "
        "obstacles, or larger cells); this service's limit is 17 (max_raster_work)",
    )


def test_far_obstacles_cost_no_raster_work(base_scenario: dict[str, Any]) -> None:
    base_scenario["obstacles"] = [_box(1e6, 1e6)] * 8
    validate_scenario(parse_scenario(base_scenario), limits=PlannerLimits(max_raster_work=9))


def test_the_measured_attack_is_refused_by_the_grid_limit_while_parsing(
    base_scenario: dict[str, Any],
) -> None:
    """The 749-byte body that took 45 s: 500,000 x 1 cells and 8 far obstacles. It is refused by
    parse_scenario (no geometry, no lock), with the default limits."""
    base_scenario.update(
        area={"width_m": 500_000, "height_m": 1},
        cell_size_m=1,
        obstacles=[_box(1e7 + i, 1e7, 1, 1) for i in range(8)],
    )
    with pytest.raises(LimitExceededError) as info:
        parse_scenario(json.loads(json.dumps(base_scenario)))
    assert _pointer_and_message(info.value) == (
        "/cell_size_m",
        "the area spans 500000 x 1 = 500000 cells of 1 m (use larger cells); this service's limit "
        "is 250000 (max_grid_cells)",
    )


def test_rasterising_is_unchanged_by_obstacle_windows(base_scenario: dict[str, Any]) -> None:
    """Cell centres on obstacle edges (closed sets) and an obstacle past the grid's edge."""
    base_scenario.update(
        area={"width_m": 60, "height_m": 40}, obstacles=[_box(15, 5, 20, 20), _box(45, 25, 100, 100)]
    )
    grid = build_instance(parse_scenario(base_scenario)).grid
    blocked = {(c, r) for c in range(1, 4) for r in range(0, 3)} | {
        (c, r) for c in range(4, 6) for r in range(2, 4)
    }
    assert grid.cells == [(c, r) for r in range(4) for c in range(6) if (c, r) not in blocked]


# --- non-finite numbers -------------------------------------------------------------------------


SCENARIO_FLOATS = [
    ("cell_size_m",),
    ("speed_mps",),
    ("epoch_s",),
    ("target_response_time_s",),
    ("exploration_rate",),
    ("area", "width_m"),
    ("start", "x_m"),
    ("obstacles", 0, "y_m"),
    ("solver", "time_limit_s"),
    ("solver", "mip_rel_gap"),
    ("solver", "coverage_time_limit_s"),
    ("base_station", "path_loss_exponent"),
    ("base_station", "reference_distance_m"),
]


def _set(doc: Any, path: tuple[str | int, ...], value: Any) -> None:
    for part in path[:-1]:
        doc = doc[part]
    doc[path[-1]] = value


def _with_everything(base: dict[str, Any]) -> dict[str, Any]:
    data = copy.deepcopy(base)
    data["obstacles"] = [_box(20, 20)]
    data["base_station"] = {"x_m": 0, "y_m": 0}
    data["solver"] = {"time_limit_s": 10, "mip_rel_gap": 0.0, "coverage_time_limit_s": 5}
    return data


@pytest.mark.parametrize("path", SCENARIO_FLOATS, ids=lambda p: "/".join(map(str, p)))
@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_non_finite_scenario_numbers_are_refused(
    base_scenario: dict[str, Any], path: tuple[str | int, ...], value: float
) -> None:
    data = _with_everything(base_scenario)
    parse_scenario(data)
    _set(data, path, value)
    with pytest.raises(InvalidScenarioError) as info:
        parse_scenario(data)
    assert [i.loc for i in info.value.issues] == [path]


def test_json_infinity_in_an_inline_profile_is_refused(base_scenario: dict[str, Any]) -> None:
    profile = builtin_profiles()["wheeled"].model_dump(exclude_none=True)
    base_scenario["fleet"]["profile"] = {**profile, "name": "inline"}
    text = json.dumps(base_scenario).replace('"battery_j": 72000.0', '"battery_j": Infinity')
    with pytest.raises(InvalidScenarioError) as info:
        parse_scenario(json.loads(text))
    assert _pointer_and_message(info.value) == ("/fleet/profile/battery_j", "Input should be a finite number")


PROFILE_FLOATS = [
    ("rx_w",),
    ("tx_w",),
    ("sensing_w",),
    ("idle_w",),
    ("battery_j",),
    ("max_speed_mps",),
    ("idle_lying_w",),
    ("motion_w_at_mps", 0, 0),
    ("motion_w_at_mps", 1, 1),
    ("sensing_components_w", "lidar_3d_and_slam"),
    ("optional_components_w", "human_recognition"),
]


@pytest.mark.parametrize("path", PROFILE_FLOATS, ids=lambda p: "/".join(map(str, p)))
@pytest.mark.parametrize("text", ["Infinity", "-Infinity", "NaN"])
def test_non_finite_profile_numbers_are_refused(path: tuple[str | int, ...], text: str) -> None:
    """Every float field of a stored profile, the value given as JSON text Python's json reads."""
    doc = builtin_profiles()["quadruped"].model_dump(mode="json", exclude_none=True)
    _set(doc, path, "SENTINEL")
    data = json.loads(json.dumps(doc).replace('"SENTINEL"', text))
    with pytest.raises(InvalidProfileError) as info:
        parse_profile(data, loc=("fleet", "profile"))
    assert [i.loc for i in info.value.issues] == [("fleet", "profile", *path)]
    assert info.value.issues[0].message == "Input should be a finite number"


# --- the JSON schema states the validators' rules -----------------------------------------------


def _validator_admits(model: type[EnergyProfile] | type[Scenario], doc: Any) -> bool:
    try:
        model.model_validate(doc)
    except ValueError:  # pydantic's ValidationError
        return False
    return True


def test_profile_schema_refuses_a_motion_speed_of_zero() -> None:
    schema = EnergyProfile.model_json_schema()
    doc = builtin_profiles()["wheeled"].model_dump(mode="json", exclude_none=True)
    assert admits(schema, doc)
    doc["motion_w_at_mps"] = [[0.0, 7.4]]
    assert not admits(schema, doc)
    assert not _validator_admits(EnergyProfile, doc)


def _number_paths(doc: Any, prefix: tuple[str | int, ...] = ()) -> list[tuple[str | int, ...]]:
    if isinstance(doc, dict):
        return [p for k, v in doc.items() for p in _number_paths(v, (*prefix, k))]
    if isinstance(doc, list):
        return [p for i, v in enumerate(doc) for p in _number_paths(v, (*prefix, i))]
    return [prefix] if isinstance(doc, int | float) and not isinstance(doc, bool) else []


PROBES = [-200.0, -1, 0, 1e-9, 0.5, 1, 2, 64, 65, 90.5, 180, 180.5, 1e9, 1.5]

# Rules the schema cannot state (they compare two values); the validator alone enforces them.
CROSS_FIELD = ("exceeds max_speed_mps", "distinct speeds", "shorter than one epoch", "is not closed")


def _agree(model: type[EnergyProfile] | type[Scenario], valid: dict[str, Any]) -> int:
    """Every number of ``valid`` set to each probe value: schema and validator agree (or the
    validator's only objection is a rule the schema cannot state). Returns the documents tried."""
    schema = model.model_json_schema()
    assert admits(schema, valid) and _validator_admits(model, valid)
    tried = 0
    for path in _number_paths(valid):
        for value in PROBES:
            doc = copy.deepcopy(valid)
            _set(doc, path, int(value) if isinstance(value, int) else value)
            by_schema, by_validator = admits(schema, doc), _validator_admits(model, doc)
            if by_schema and not by_validator:
                with pytest.raises(ValueError, match="|".join(CROSS_FIELD)):
                    model.model_validate(doc)
            else:
                assert by_schema == by_validator, (path, value, by_schema)
            tried += 1
    return tried


def test_profile_schema_agrees_with_the_validator_on_every_number() -> None:
    for profile in builtin_profiles().values():
        doc = profile.model_dump(mode="json", exclude_none=True)
        assert _agree(EnergyProfile, doc) == len(_number_paths(doc)) * len(PROBES)


def test_scenario_schema_agrees_with_the_validator_on_every_number(base_scenario: dict[str, Any]) -> None:
    rectangle = _with_everything(base_scenario)
    rectangle["blocked_cells"] = [[1, 2]]
    rectangle["area"]["origin"] = {"lon": 2.15, "lat": 41.4}
    polygon = _polygon_scenario(base_scenario, obstacles=1)
    polygon["start"] = {"lon": 2.1501, "lat": 41.4001}
    for doc in (rectangle, polygon):
        assert _agree(Scenario, doc) == len(_number_paths(doc)) * len(PROBES)


@pytest.mark.parametrize(
    "start",
    [
        {"x_m": 5, "y_m": 5},
        {"lon": 2.1501, "lat": 41.4001},
        {"x_m": 5},
        {"lon": 2.1501},
        {"x_m": 5, "y_m": 5, "lon": 2.1501},
        {"x_m": 5, "y_m": 5, "lon": None, "lat": None},
        {"x_m": None, "y_m": 5, "lon": 2.1501, "lat": 41.4001},
        {},
    ],
)
@pytest.mark.parametrize("origin", [None, {"lon": 2.15, "lat": 41.4}])
def test_start_point_rules_agree(base_scenario: dict[str, Any], start: dict[str, Any], origin: Any) -> None:
    base_scenario["start"] = start
    if origin is not None:
        base_scenario["area"]["origin"] = origin
    schema = Scenario.model_json_schema()
    assert admits(schema, base_scenario) == _validator_admits(Scenario, base_scenario)


@pytest.mark.parametrize(
    ("value", "valid"),
    [
        ("2026-05-01T08:00:00Z", True),
        ("2026-05-01T08:00:00.123456789+05:30", True),
        ("2026-05-01t08:00:00z", True),
        ("2026-05-01T08:00:00-00:00", True),
        (None, True),
        ("2026-05-01T08:00:00", False),
        ("2026-05-01 08:00:00Z", False),
        ("2026-05-01T08:00:00+0200", False),
        ("2026-05-01T08:00Z", False),
        ("2026-05-01", False),
        ("1700000000", False),
        ("", False),
        (1700000000, False),
    ],
)
def test_start_time_schema_agrees_with_the_validator(
    base_scenario: dict[str, Any], value: Any, valid: bool
) -> None:
    base_scenario["start_time"] = value
    schema = Scenario.model_json_schema()
    assert admits(schema, base_scenario) == _validator_admits(Scenario, base_scenario) == valid


def test_geojson_obstacle_on_a_rectangle_area_agrees(base_scenario: dict[str, Any]) -> None:
    base_scenario["obstacles"] = [{"type": "Polygon", "coordinates": [_ring(2.15, 41.4)]}]
    assert not admits(Scenario.model_json_schema(), base_scenario)
    assert not _validator_admits(Scenario, base_scenario)


# --- the antimeridian ---------------------------------------------------------------------------


def _square(west: float, east: float, cell_size_m: float = 20) -> dict[str, Any]:
    ring = [[west, -0.001], [east, -0.001], [east, 0.001], [west, 0.001], [west, -0.001]]
    return {
        "name": "straddle",
        "area": {"polygon": {"type": "Polygon", "coordinates": [ring]}},
        "cell_size_m": cell_size_m,
        "speed_mps": 1.0,
        "exploration_rate": 0.3,
        "target_response_time_s": 10 * cell_size_m,
        "fleet": {"profile": "wheeled", "available": 2},
    }


def test_an_area_straddling_the_antimeridian_has_its_own_size() -> None:
    """0.002 x 0.002 degrees at the equator: 222.6 m x 221.1 m, 12 x 12 cells of 20 m, of which
    the 11 x 11 whose centres are inside are free; the same square at lon 0 gives the same."""
    straddling = build_instance(parse_scenario(_square(179.999, -179.999))).grid
    at_greenwich = build_instance(parse_scenario(_square(-0.001, 0.001))).grid
    assert (straddling.cols, straddling.rows, straddling.free_count) == (12, 12, 121)
    assert straddling.cells == at_greenwich.cells
    assert straddling.area_local.area == pytest.approx(222.639 * 221.149, rel=1e-5)
    assert straddling.area_local.area == pytest.approx(at_greenwich.area_local.area, rel=1e-9)


def _longitudes(coords: Any) -> list[float]:
    if isinstance(coords[0], int | float):
        return [coords[0]]
    return [lon for c in coords for lon in _longitudes(c)]


def test_geojson_of_a_straddling_area_is_cut_at_the_antimeridian() -> None:
    scenario = parse_scenario(_square(179.999, -179.999, cell_size_m=80))
    geojson = plan_to_geojson(plan_mission(scenario), scenario)
    for feature in geojson["features"]:
        assert all(-180 <= lon <= 180 for lon in _longitudes(feature["geometry"]["coordinates"]))
    area = geojson["features"][0]["geometry"]
    assert area["type"] == "MultiPolygon"
    east, west = sorted(area["coordinates"], key=lambda p: -p[0][0][0])
    assert sorted({lon for lon, _ in east[0]}) == [179.999, 180.0]
    assert sorted({lon for lon, _ in west[0]}) == [-180.0, -179.999]


# --- models too large to build -----------------------------------------------------------------


@pytest.mark.parametrize(("cols", "rows", "instants", "robots"), [(3, 1, 20, 2), (4, 3, 9, 3), (5, 5, 12, 1)])
def test_model_terms_are_counted_before_the_build(
    base_scenario: dict[str, Any], cols: int, rows: int, instants: int, robots: int
) -> None:
    """The counts are upper bounds, within 5 %, of the terms Pyomo builds."""
    del base_scenario["start"]
    base_scenario.update(
        area={"width_m": 10 * cols, "height_m": 10 * rows}, target_response_time_s=10 * instants
    )
    instance = build_instance(parse_scenario(base_scenario))
    bound = exploration_bound(instance)

    def built(model: Any) -> int:
        rows_ = model.component_data_objects(pyo.Constraint, active=True)
        return sum(len(generate_standard_repn(c.body, compute_values=False).linear_vars) for c in rows_)

    flow, robot = (
        built(build_flow_model(instance, robots, bound)),
        built(build_model(instance, robots, bound)),
    )
    assert flow <= flow_model_terms(instance) <= 1.05 * flow
    assert robot <= robot_model_terms(instance, robots) <= 1.05 * robot


def _corridor(base: dict[str, Any], formulation: str) -> dict[str, Any]:
    """Three cells in a row, the start in the middle, one robot: the greedy takes 3 epochs, the
    counting bound says 2, so the default formulation needs its flow model to prove 3."""
    base.update(
        area={"width_m": 30, "height_m": 10},
        start={"x_m": 15, "y_m": 5},
        exploration_rate=1.0,
        target_response_time_s=50,
        fleet={"profile": "wheeled", "available": 1},
        solver={"formulation": formulation},
    )
    return base


def test_default_trial_above_the_terms_limit_rests_on_the_constructive_plan(
    base_scenario: dict[str, Any],
) -> None:
    scenario = parse_scenario(_corridor(base_scenario, "default"))
    terms = flow_model_terms(build_instance(scenario))
    proven = plan_mission(scenario, limits=PlannerLimits(exhaustive_max_cells=0, max_model_terms=terms))
    assert [(t.outcome, t.completion_epochs) for t in proven.trials] == [("optimal", 3)]
    capped = plan_mission(scenario, limits=PlannerLimits(exhaustive_max_cells=0, max_model_terms=terms - 1))
    (trial,) = capped.trials
    assert (trial.outcome, trial.completion_epochs, trial.completion_lower_bound_epochs) == ("feasible", 3, 2)
    assert trial.reason == (
        f"plan of 3 epochs (constructive plan; the exact model ({terms} constraint terms) is above "
        f"the limit {terms - 1}); completion lower bound 2 epochs, not proven optimal"
    )


def test_paper_scenario_above_the_terms_limit_is_refused(base_scenario: dict[str, Any]) -> None:
    scenario = parse_scenario(_corridor(base_scenario, "paper"))
    terms = robot_model_terms(build_instance(scenario), 1)
    validate_scenario(scenario, limits=PlannerLimits(max_model_terms=terms))
    with pytest.raises(LimitExceededError) as info:
        validate_scenario(scenario, limits=PlannerLimits(max_model_terms=terms - 1))
    assert _pointer_and_message(info.value) == (
        "/target_response_time_s",
        f"the model for 1 robots over 5 instants and 3 cells has {terms} constraint terms (use a "
        "shorter target_response_time_s or the 'default' formulation); this service's limit is "
        f"{terms - 1} (max_model_terms)",
    )


# --- the service's settings ---------------------------------------------------------------------


@pytest.mark.parametrize("name", list(PlannerLimits.model_fields))
def test_each_limit_is_a_setting(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each field of PlannerLimits is the flat variable SARPLAN_<FIELD>, its default the field's."""
    assert getattr(Settings().planner_limits, name) == getattr(PlannerLimits(), name)
    monkeypatch.setenv(f"SARPLAN_{name.upper()}", "1234")
    assert getattr(Settings().planner_limits, name) == 1234
    monkeypatch.setenv(f"SARPLAN_{name.upper()}", "-1")
    with pytest.raises(ValidationError) as info:
        Settings()
    assert [e["loc"] for e in info.value.errors()] == [("planner", name)]


def test_limits_given_as_keywords_flat_or_nested(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SARPLAN_MAX_CELLS", "40")
    monkeypatch.setenv("SARPLAN_CONSTRUCT_WORK", "7")
    assert Settings().planner_limits == PlannerLimits(max_cells=40, construct_work=7)
    # A keyword beats the environment, limit by limit ...
    assert Settings(max_cells=30).planner_limits == PlannerLimits(max_cells=30, construct_work=7)
    # ... and a PlannerLimits given whole is taken whole.
    given = PlannerLimits(max_cells=30)
    assert Settings(planner=given).planner_limits == given
    both = Settings(planner=given, max_instants=9)
    assert both.planner_limits == PlannerLimits(max_cells=30, max_instants=9)


def test_settings_survive_their_json_dump() -> None:
    """The embedded mode hands its children Settings as JSON."""
    settings = Settings(max_cells=30, exhaustive_max_states=0)
    again = Settings.model_validate(settings.model_dump(mode="json"))
    assert again.planner_limits == PlannerLimits(max_cells=30, exhaustive_max_states=0)


# --- booleans and epochs that no float can hold (found by schemathesis) ---------------------------


@pytest.mark.parametrize(
    ("path", "value"),
    [
        (("cell_size_m",), True),
        (("exploration_rate",), False),
        (("fleet", "available"), True),
        (("solver", "seed"), False),
        (("blocked_cells",), [[True, 0]]),
    ],
)
def test_true_and_false_are_not_numbers(
    base_scenario: dict[str, Any], path: tuple[str, ...], value: Any
) -> None:
    doc = copy.deepcopy(base_scenario)
    doc.setdefault("solver", {})
    _set(doc, path, value)
    with pytest.raises(InvalidScenarioError) as caught:
        parse_scenario(doc)
    assert caught.value.issues[0].pointer.startswith("/" + "/".join(path))
    assert not admits(Scenario.model_json_schema(), doc)


def test_integers_written_as_floats_stay_integers(base_scenario: dict[str, Any]) -> None:
    base_scenario["fleet"]["available"] = 2.0
    assert parse_scenario(base_scenario).fleet.available == 2


def test_a_profile_flag_is_not_a_power() -> None:
    doc = builtin_profiles()["wheeled"].model_dump(mode="json", exclude_none=True)
    doc["idle_lying_w"] = False
    with pytest.raises(InvalidScenarioError) as caught:
        parse_profile(doc)
    assert caught.value.issues[0].pointer == "/idle_lying_w"


def test_an_epoch_that_underflows_is_refused_not_divided_by(base_scenario: dict[str, Any]) -> None:
    base_scenario.update(cell_size_m=5e-324, speed_mps=2.0)
    with pytest.raises(InvalidScenarioError) as caught:
        validate_scenario(parse_scenario(base_scenario))
    assert caught.value.issues[0].pointer in ("/cell_size_m", "/area/width_m")
