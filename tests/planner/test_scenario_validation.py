"""Bad scenarios give errors that name the field and the reason."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import pytest

from app.planner import (
    InvalidScenarioError,
    LimitExceededError,
    PlannerLimits,
    parse_scenario,
    validate_scenario,
)


def _issues(data: dict[str, Any], limits: PlannerLimits | None = None) -> dict[str, str]:
    with pytest.raises(InvalidScenarioError) as info:
        validate_scenario(parse_scenario(data), limits=limits)
    return {i.field: i.message for i in info.value.issues}


def test_valid_scenario_passes(base_scenario: dict[str, Any]) -> None:
    validate_scenario(parse_scenario(base_scenario))


@pytest.mark.parametrize("rate", [0, -0.1, 1.01, 2])
def test_exploration_rate_outside_unit_interval(base_scenario: dict[str, Any], rate: float) -> None:
    base_scenario["exploration_rate"] = rate
    issues = _issues(base_scenario)
    assert list(issues) == ["exploration_rate"]


@pytest.mark.parametrize(
    "field",
    ["cell_size_m", "speed_mps", "epoch_s", "target_response_time_s"],
)
@pytest.mark.parametrize("value", [0, -5])
def test_non_positive_sizes_and_times(base_scenario: dict[str, Any], field: str, value: float) -> None:
    base_scenario[field] = value
    issues = _issues(base_scenario)
    assert field in issues
    assert "greater than 0" in issues[field]


def test_non_positive_area(base_scenario: dict[str, Any]) -> None:
    base_scenario["area"] = {"width_m": 0, "height_m": 30}
    issues = _issues(base_scenario)
    assert "area.width_m" in issues


def test_response_time_shorter_than_one_epoch(base_scenario: dict[str, Any]) -> None:
    base_scenario["target_response_time_s"] = 9.5
    issues = _issues(base_scenario)
    assert issues == {"target_response_time_s": "9.5 s is shorter than one epoch (10 s)"}


def test_response_time_shorter_than_default_epoch(base_scenario: dict[str, Any]) -> None:
    del base_scenario["epoch_s"]
    base_scenario["speed_mps"] = 0.5  # default epoch = 10 m / 0.5 m/s = 20 s
    base_scenario["target_response_time_s"] = 15
    issues = _issues(base_scenario)
    assert issues == {"target_response_time_s": "15 s is shorter than one epoch (20 s)"}


def test_start_outside_area(base_scenario: dict[str, Any]) -> None:
    base_scenario["start"] = {"x_m": 35, "y_m": 5}
    issues = _issues(base_scenario)
    assert issues == {"start": "(35, 5) m is outside the area"}


def test_start_in_obstacle(base_scenario: dict[str, Any]) -> None:
    base_scenario["obstacles"] = [{"x_m": 0, "y_m": 0, "width_m": 10, "height_m": 10}]
    issues = _issues(base_scenario)
    assert issues == {"start": "(5, 5) m lies in cell [0, 0], which is in an obstacle or outside the area"}


def test_start_in_blocked_cell(base_scenario: dict[str, Any]) -> None:
    base_scenario["blocked_cells"] = [[0, 0]]
    issues = _issues(base_scenario)
    assert issues == {"start": "(5, 5) m is in blocked cell [0, 0]"}


def test_blocked_cell_outside_grid(base_scenario: dict[str, Any]) -> None:
    base_scenario["blocked_cells"] = [[1, 1], [3, 0]]
    issues = _issues(base_scenario)
    assert issues == {"blocked_cells.1": "cell [3, 0] is outside the 3 x 3 grid"}


def test_unknown_profile(base_scenario: dict[str, Any]) -> None:
    base_scenario["fleet"]["profile"] = "hovercraft"
    issues = _issues(base_scenario)
    assert issues == {
        "fleet.profile": "unknown energy profile 'hovercraft'; known profiles: quadruped, wheeled"
    }


def test_speed_above_profile_maximum(base_scenario: dict[str, Any]) -> None:
    base_scenario["speed_mps"] = 2.5
    issues = _issues(base_scenario)
    assert issues == {"speed_mps": "2.5 m/s is above the maximum speed of profile 'wheeled' (2 m/s)"}


def test_area_without_free_cell(base_scenario: dict[str, Any]) -> None:
    base_scenario["obstacles"] = [{"x_m": 0, "y_m": 0, "width_m": 30, "height_m": 30}]
    del base_scenario["start"]
    issues = _issues(base_scenario)
    assert issues == {"area": "the area has no free cell (every cell centre is outside it or blocked)"}


def test_too_many_cells(base_scenario: dict[str, Any]) -> None:
    with pytest.raises(LimitExceededError) as info:
        validate_scenario(parse_scenario(base_scenario), limits=PlannerLimits(max_cells=8))
    assert [(i.field, i.message) for i in info.value.issues] == [
        ("cell_size_m", "9 free cells exceed the configured limit of 8; use larger cells")
    ]


def test_model_too_large(base_scenario: dict[str, Any]) -> None:
    base_scenario["solver"] = {"formulation": "paper"}  # the default falls back to bounds instead
    with pytest.raises(LimitExceededError) as info:
        validate_scenario(parse_scenario(base_scenario), limits=PlannerLimits(max_model_binaries=50))
    (issue,) = info.value.issues
    assert issue.field == "fleet.available"
    # 2 robots, 4 instants, reach 1 + 4 + 9 + 9 = 23 (robot, instant, cell) triples per robot
    assert issue.message == (
        "the model for 2 robots over 4 instants and 9 cells has 73 binaries, above the configured limit of 50"
    )


def test_too_many_robots_and_instants(base_scenario: dict[str, Any]) -> None:
    base_scenario["fleet"]["available"] = 7
    base_scenario["target_response_time_s"] = 1000
    with pytest.raises(LimitExceededError) as info:
        validate_scenario(
            parse_scenario(base_scenario), limits=PlannerLimits(max_fleet_size=5, max_instants=50)
        )
    assert {i.field: i.message for i in info.value.issues} == {
        "target_response_time_s": "100 instants (TRT / epoch_s) exceed the configured limit of 50",
        "fleet.available": "7 robots exceed the configured limit of 5",
    }


def test_unknown_field_rejected(base_scenario: dict[str, Any]) -> None:
    base_scenario["colour"] = "red"
    base_scenario["fleet"]["size"] = 3
    issues = _issues(base_scenario)
    assert issues == {"colour": "unknown field", "fleet.size": "unknown field"}


def test_missing_fields_named(base_scenario: dict[str, Any]) -> None:
    del base_scenario["fleet"]
    del base_scenario["exploration_rate"]
    issues = _issues(base_scenario)
    assert issues == {"fleet": "field required", "exploration_rate": "field required"}


def test_connectivity_must_be_4_or_8(base_scenario: dict[str, Any]) -> None:
    base_scenario["connectivity"] = 6
    issues = _issues(base_scenario)
    assert list(issues) == ["connectivity"]


def test_inline_profile_is_validated(base_scenario: dict[str, Any]) -> None:
    base_scenario["fleet"]["profile"] = {
        "name": "bad",
        "rx_w": -1.0,
        "tx_w": 1.0,
        "sensing_w": 3.0,
        "idle_w": 1.0,
        "motion_w_at_mps": [],
        "battery_j": 400.0,
        "max_speed_mps": 2.0,
    }
    issues = _issues(base_scenario)
    assert "fleet.profile.rx_w" in issues
    assert "fleet.profile.motion_w_at_mps" in issues


def test_geojson_obstacle_needs_polygon_area(base_scenario: dict[str, Any]) -> None:
    base_scenario["obstacles"] = [
        {"type": "Polygon", "coordinates": [[[0, 0], [0.001, 0], [0.001, 0.001], [0, 0]]]}
    ]
    issues = _issues(base_scenario)
    assert issues == {"obstacles.0": "a GeoJSON obstacle needs a polygon area; use a local rectangle here"}


def test_lonlat_start_needs_georeferenced_area(base_scenario: dict[str, Any]) -> None:
    base_scenario["start"] = {"lon": 2.0, "lat": 41.0}
    issues = _issues(base_scenario)
    assert issues == {"start": "lon/lat needs a georeferenced area (area.origin); give x_m and y_m"}


def test_unclosed_polygon_ring(base_scenario: dict[str, Any]) -> None:
    base_scenario["area"] = {
        "polygon": {
            "type": "Polygon",
            "coordinates": [[[2.0, 41.0], [2.001, 41.0], [2.001, 41.001], [2.0, 41.001]]],
        }
    }
    del base_scenario["start"]
    issues = _issues(base_scenario)
    assert issues == {"area.polygon.coordinates": "ring 0 is not closed: first and last positions differ"}


def test_start_time_with_an_offset_or_z_is_read_as_given(base_scenario: dict[str, Any]) -> None:
    base_scenario["start_time"] = "2026-05-01T10:00:00+02:00"
    scenario = parse_scenario(base_scenario)
    assert scenario.start_time == datetime(2026, 5, 1, 8, tzinfo=UTC)
    assert scenario.start_time.utcoffset() == timedelta(hours=2)
    assert scenario.model_dump(mode="json")["start_time"] == "2026-05-01T10:00:00+02:00"
    base_scenario["start_time"] = "2026-05-01t08:00:00.25z"  # RFC 3339 allows lower case
    assert parse_scenario(base_scenario).start_time == datetime(2026, 5, 1, 8, 0, 0, 250000, tzinfo=UTC)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (
            "2026-05-01T08:00:00",
            "a time without a UTC offset names no instant: end it with Z or +hh:mm, "
            "e.g. 2026-05-01T08:00:00Z",
        ),
        (
            "2026-05-01 08:00:00Z",
            "'2026-05-01 08:00:00Z' is not an RFC 3339 date-time such as 2026-05-01T08:00:00Z",
        ),
        ("1700000000", "'1700000000' is not an RFC 3339 date-time such as 2026-05-01T08:00:00Z"),
        (1700000000, "give an ISO 8601 date-time string with a UTC offset, e.g. 2026-05-01T08:00:00Z"),
        (
            "2026-02-30T08:00:00Z",
            "'2026-02-30T08:00:00Z' is not a valid date-time (day is out of range for month)",
        ),
        (
            "9999-12-31T23:59:30Z",
            "the mission's times, from 9999-12-31T23:59:30+00:00 to target_response_time_s (40 s) later, "
            "must lie within the years 1 to 9999 in UTC",
        ),
    ],
)
def test_start_time_without_an_offset_or_not_a_date_time_is_refused(
    base_scenario: dict[str, Any], value: object, message: str
) -> None:
    base_scenario["start_time"] = value
    assert _issues(base_scenario) == {"start_time": message}
